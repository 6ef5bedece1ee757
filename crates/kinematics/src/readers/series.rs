//! One arm's joint-state messages as recorded ([`ArmSeries`], [`TopicSeries`]): values in dVRK order per message,
//! in message order, with their times; and the one home of the bag readers' linear interpolation
//! ([`TopicSeries::sample_at`]), which never extrapolates.

use crate::error::{KinematicsError, Result};
use crate::readers::csv::ns_to_seconds;
use crate::readers::names;
use crate::readers::rosmsg::JointStateMsg;
use crate::source::ArmKind;

/// What a joint-state topic holds for its arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The arm's joints (PSM: 6, or 7 with the jaw in dVRK 1.4; ECM: 4).
    Joints,
    /// A PSM's jaw (one value).
    Jaw,
}

/// One joint-state topic's values in dVRK order, per message, in message order.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSeries {
    topic: String,
    file: String,
    role: Role,
    kind: ArmKind,
    width: usize,
    times_ns: Vec<u64>,
    values: Vec<f64>,
    sorted_times_ns: Vec<u64>,
    sorted_values: Vec<f64>,
}

impl TopicSeries {
    pub(crate) fn new(file: &str, topic: &str, role: Role, kind: ArmKind) -> Self {
        Self {
            topic: topic.to_string(),
            file: file.to_string(),
            role,
            kind,
            width: 0,
            times_ns: Vec::new(),
            values: Vec::new(),
            sorted_times_ns: Vec::new(),
            sorted_values: Vec::new(),
        }
    }

    /// Adds one decoded message (`location` names the file, topic and 1-based message index) at `time_ns`.
    pub(crate) fn push(&mut self, msg: &JointStateMsg, time_ns: u64, location: &str) -> Result<()> {
        let picks = match self.role {
            Role::Joints => joint_positions(msg, self.kind, location)?,
            Role::Jaw => jaw_position(msg, location)?,
        };
        if self.times_ns.is_empty() {
            self.width = picks.len();
        } else if picks.len() != self.width {
            return Err(KinematicsError::JointCount {
                location: location.to_string(),
                arm: self.kind.to_string(),
                expected: format!("{} (as in the topic's first message)", self.width),
                got: picks.len(),
            });
        }
        let names = self.kind.joint_names();
        for (k, &p) in picks.iter().enumerate() {
            let value = msg.position.get(p).copied().unwrap_or(f64::NAN);
            if !value.is_finite() {
                let joint = if self.role == Role::Jaw {
                    names.len().saturating_sub(1)
                } else {
                    k
                };
                return Err(KinematicsError::NotFinite {
                    location: format!("{location}, position[{p}]"),
                    index: joint + 1,
                    name: names.get(joint).copied().unwrap_or("?").to_string(),
                    value,
                });
            }
            self.values.push(value);
        }
        self.times_ns.push(time_ns);
        Ok(())
    }

    /// Builds the time-sorted copy the sampling uses (stable: messages with the same time keep their order).
    pub(crate) fn finish(&mut self) {
        let mut order: Vec<usize> = (0..self.times_ns.len()).collect();
        order.sort_by_key(|&i| self.times_ns.get(i).copied().unwrap_or(0));
        let w = self.width;
        self.sorted_times_ns = order
            .iter()
            .filter_map(|&i| self.times_ns.get(i).copied())
            .collect();
        self.sorted_values = order
            .iter()
            .filter_map(|&i| self.values.get(i * w..(i + 1) * w))
            .flatten()
            .copied()
            .collect();
    }

    /// The topic's name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Joints or jaw.
    pub fn role(&self) -> Role {
        self.role
    }

    /// Values per message (PSM joints 6 or 7, ECM 4, jaw 1).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of messages.
    pub fn len(&self) -> usize {
        self.times_ns.len()
    }

    /// No messages.
    pub fn is_empty(&self) -> bool {
        self.times_ns.is_empty()
    }

    /// Each message's time (ns since the epoch), in message order.
    pub fn times_ns(&self) -> &[u64] {
        &self.times_ns
    }

    /// Message `i`'s values (0-based, message order), in dVRK order.
    pub fn values(&self, i: usize) -> Option<&[f64]> {
        self.values.get(i * self.width..(i + 1) * self.width)
    }

    /// All values, message order, `len() × width()` row-major.
    pub fn all_values(&self) -> &[f64] {
        &self.values
    }

    /// How many messages have an earlier time than the message before them.
    pub fn out_of_order(&self) -> usize {
        self.times_ns.windows(2).filter(|w| w[1] < w[0]).count()
    }

    /// The largest time between consecutive messages once sorted by time, in ns (0 with fewer than 2).
    pub fn max_gap_ns(&self) -> u64 {
        self.sorted_times_ns
            .windows(2)
            .map(|w| w[1] - w[0])
            .max()
            .unwrap_or(0)
    }

    /// The time between the two messages around `t_ns` (ns): 0 when a message lies exactly at `t_ns`,
    /// `u64::MAX` outside [first, last].
    pub fn gap_around_ns(&self, t_ns: u64) -> u64 {
        let after = self.sorted_times_ns.partition_point(|&s| s <= t_ns);
        let Some(a) = after.checked_sub(1) else {
            return u64::MAX;
        };
        match (self.sorted_times_ns.get(a), self.sorted_times_ns.get(after)) {
            (Some(&ta), _) if ta == t_ns => 0,
            (Some(&ta), Some(&tb)) => tb - ta,
            _ => u64::MAX,
        }
    }

    /// The earliest message time (ns; 0 when there are no messages, never for a topic read from a recording).
    pub fn first_ns(&self) -> u64 {
        self.sorted_times_ns.first().copied().unwrap_or(0)
    }

    /// The latest message time (ns; 0 when there are no messages).
    pub fn last_ns(&self) -> u64 {
        self.sorted_times_ns.last().copied().unwrap_or(0)
    }

    /// Appends the values at `t_ns`, interpolated linearly between the two messages around it (by time; a message
    /// exactly at `t_ns` is taken as is). A time outside [first, last] is an error, never an extrapolation.
    pub fn sample_at(&self, t_ns: u64, out: &mut Vec<f64>) -> Result<()> {
        let w = self.width;
        let outside = || {
            KinematicsError::parse(
                &self.file,
                format!(
                    "topic {}: time {t_ns} ns ({:.6} s) is outside its messages' times {} … {} (values are not \
                     extrapolated)",
                    self.topic,
                    ns_to_seconds(t_ns),
                    self.first_ns(),
                    self.last_ns(),
                ),
            )
        };
        let after = self.sorted_times_ns.partition_point(|&s| s <= t_ns);
        let a = after.checked_sub(1).ok_or_else(outside)?;
        let ta = *self.sorted_times_ns.get(a).ok_or_else(outside)?;
        let va = self
            .sorted_values
            .get(a * w..(a + 1) * w)
            .ok_or_else(outside)?;
        if ta == t_ns {
            out.extend_from_slice(va);
            return Ok(());
        }
        let tb = *self.sorted_times_ns.get(after).ok_or_else(outside)?;
        let vb = self
            .sorted_values
            .get(after * w..(after + 1) * w)
            .ok_or_else(outside)?;
        let f = (t_ns - ta) as f64 / (tb - ta) as f64;
        out.extend(va.iter().zip(vb).map(|(a, b)| a + f * (b - a)));
        Ok(())
    }
}

/// One arm's joint messages and, for a PSM with a jaw topic, its jaw messages, as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSeries {
    /// The arm's name as in the topics (`PSM1`, `ECM`).
    pub arm: String,
    /// PSM or ECM.
    pub kind: ArmKind,
    /// The joint topic.
    pub joints: TopicSeries,
    /// The jaw topic, when the bag has one for this arm.
    pub jaw: Option<TopicSeries>,
}

impl ArmSeries {
    /// The topics: joints, then the jaw.
    pub fn topics(&self) -> impl Iterator<Item = &TopicSeries> {
        std::iter::once(&self.joints).chain(self.jaw.as_ref())
    }

    /// Values per sample: the joints (6 for a PSM with a jaw topic, whose jaw wins over a 7th joint value), then
    /// the jaw.
    pub fn width(&self) -> usize {
        self.joint_columns() + usize::from(self.jaw.is_some())
    }

    fn joint_columns(&self) -> usize {
        if self.jaw.is_some() {
            names::required_joints(self.kind).min(self.joints.width())
        } else {
            self.joints.width()
        }
    }

    /// Number of joint messages.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// No joint messages.
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Out-of-order messages of all its topics ([`TopicSeries::out_of_order`]).
    pub fn out_of_order(&self) -> usize {
        self.topics().map(TopicSeries::out_of_order).sum()
    }

    /// The largest gap of its topics (ns, [`TopicSeries::max_gap_ns`]).
    pub fn max_gap_ns(&self) -> u64 {
        self.topics()
            .map(TopicSeries::max_gap_ns)
            .max()
            .unwrap_or(0)
    }

    /// The longest of its topics' gaps around `t_ns` (ns, [`TopicSeries::gap_around_ns`]).
    pub fn gap_around_ns(&self, t_ns: u64) -> u64 {
        self.topics()
            .map(|s| s.gap_around_ns(t_ns))
            .max()
            .unwrap_or(u64::MAX)
    }

    /// The first time all its topics cover: the latest of their first message times (ns).
    pub fn first_ns(&self) -> u64 {
        self.topics().map(TopicSeries::first_ns).max().unwrap_or(0)
    }

    /// The last time all its topics cover: the earliest of their last message times (ns).
    pub fn last_ns(&self) -> u64 {
        self.topics().map(TopicSeries::last_ns).min().unwrap_or(0)
    }

    /// Appends [`Self::width`] values at `t_ns`: the joints, then the jaw, each interpolated linearly
    /// ([`TopicSeries::sample_at`]); an error outside any of its topics' times.
    pub fn sample_at(&self, t_ns: u64, out: &mut Vec<f64>) -> Result<()> {
        let start = out.len();
        self.joints.sample_at(t_ns, out)?;
        out.truncate(start + self.joint_columns());
        if let Some(jaw) = &self.jaw {
            jaw.sample_at(t_ns, out)?;
        }
        Ok(())
    }
}

/// Which message positions give the arm's joints in dVRK order (PSM: 6, or 7 with the jaw; ECM: 4).
pub(crate) fn joint_positions(
    msg: &JointStateMsg,
    kind: ArmKind,
    location: &str,
) -> Result<Vec<usize>> {
    let n = msg.position.len();
    if !msg.name.is_empty() && msg.name.len() != n {
        return Err(KinematicsError::parse(
            location,
            format!("{} joint names but {n} positions", msg.name.len()),
        ));
    }
    let short = names::short_names(kind);
    let mut slots: Vec<Option<usize>> = vec![None; short.len()];
    for (p, name) in msg.name.iter().enumerate() {
        if let Some(j) = names::joint_index(kind, name) {
            match slots.get_mut(j) {
                Some(slot @ None) => *slot = Some(p),
                _ => {
                    return Err(KinematicsError::parse(
                        location,
                        format!("joint name {name:?} appears twice in {:?}", msg.name),
                    ))
                }
            }
        }
    }
    if slots.iter().all(Option::is_none) {
        // No names, or none the reader knows: by position.
        if !kind.accepted_counts().contains(&n) {
            return Err(KinematicsError::JointCount {
                location: location.to_string(),
                arm: kind.to_string(),
                expected: kind.accepted_in_words().into(),
                got: n,
            });
        }
        return Ok((0..n).collect());
    }
    let required = names::required_joints(kind);
    let missing: Vec<&str> = (0..required)
        .filter(|&j| slots.get(j).is_some_and(Option::is_none))
        .filter_map(|j| kind.joint_names().get(j).copied())
        .collect();
    if !missing.is_empty() {
        return Err(KinematicsError::parse(
            location,
            format!(
                "no joint named {} among the names {:?}",
                missing.join(", "),
                msg.name
            ),
        ));
    }
    Ok(slots.into_iter().map_while(|s| s).collect())
}

/// Which message position holds the jaw: the only one, or the one named `jaw`.
pub(crate) fn jaw_position(msg: &JointStateMsg, location: &str) -> Result<Vec<usize>> {
    let n = msg.position.len();
    if !msg.name.is_empty() && msg.name.len() != n {
        return Err(KinematicsError::parse(
            location,
            format!("{} joint names but {n} positions", msg.name.len()),
        ));
    }
    if n == 1 {
        return Ok(vec![0]);
    }
    let jaw = names::short_names(ArmKind::Psm).len() - 1;
    match msg
        .name
        .iter()
        .position(|name| names::joint_index(ArmKind::Psm, name) == Some(jaw))
    {
        Some(p) => Ok(vec![p]),
        None => Err(KinematicsError::JointCount {
            location: location.to_string(),
            arm: "PSM jaw".into(),
            expected: "1 (or a value named jaw)".into(),
            got: n,
        }),
    }
}
