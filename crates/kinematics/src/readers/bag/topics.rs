//! Topic selection: which topics hold each dVRK arm's joints and jaw (by software generation), and reading those
//! topics' messages into per-arm series.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use crate::error::{KinematicsError, Result};
use crate::readers::rosmsg;
use crate::readers::series::Role;
use crate::source::ArmKind;

use super::container::Container;
use super::{ArmSeries, BagOptions, TopicSeries, JOINT_STATE_TYPE};

/// dVRK software generations, in order of preference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Generation {
    V2,
    V1_5,
    V1_4,
}

/// The arm, generation and role of a dVRK joint-state topic.
fn classify(topic: &str) -> Option<(&str, Generation, Role)> {
    let parts: Vec<&str> = topic.split('/').filter(|p| !p.is_empty()).collect();
    let (arm, generation, role) = match parts.as_slice() {
        [arm, "measured_js"] => (*arm, Generation::V2, Role::Joints),
        [arm, "jaw", "measured_js"] => (*arm, Generation::V2, Role::Jaw),
        ["dvrk", arm, "state_joint_current"] => (*arm, Generation::V1_5, Role::Joints),
        ["dvrk", arm, "state_jaw_current"] => (*arm, Generation::V1_5, Role::Jaw),
        ["dvrk", arm, "position_joint_current" | "joint_position_current"] => {
            (*arm, Generation::V1_4, Role::Joints)
        }
        _ => return None,
    };
    let kind = ArmKind::of_arm_name(arm)?;
    if role == Role::Jaw && kind != ArmKind::Psm {
        return None;
    }
    Some((arm, generation, role))
}

/// The topics read for one arm.
#[derive(Debug)]
pub(super) struct ArmPlan {
    pub(super) arm: String,
    pub(super) kind: ArmKind,
    joints: String,
    jaw: Option<String>,
}

pub(super) fn plan_arms(
    topic_names: &BTreeSet<String>,
    options: &BagOptions,
    file: &str,
) -> Result<Vec<ArmPlan>> {
    let topics: BTreeSet<&str> = topic_names.iter().map(String::as_str).collect();
    // arm → (generation, role, topic)
    let mut found: BTreeMap<&str, Vec<(Generation, Role, &str)>> = BTreeMap::new();
    for &t in &topics {
        if let Some((arm, generation, role)) = classify(t) {
            found.entry(arm).or_default().push((generation, role, t));
        }
    }
    let topic_list = || {
        if topics.is_empty() {
            "the bag has no topics".to_string()
        } else {
            format!(
                "topics found: {}",
                topics.iter().copied().collect::<Vec<_>>().join(", ")
            )
        }
    };
    let with_joints: Vec<&str> = found
        .iter()
        .filter(|(_, v)| v.iter().any(|(_, r, _)| *r == Role::Joints))
        .map(|(a, _)| *a)
        .collect();
    let mut arms: Vec<&str> = Vec::new();
    if options.arms.is_empty() {
        if with_joints.is_empty() {
            return Err(KinematicsError::invalid(
                file,
                format!(
                    "no dVRK joint topics (/PSMn/measured_js, /ECM/measured_js, /dvrk/PSMn/state_joint_current, …); {}",
                    topic_list()
                ),
            ));
        }
        arms = with_joints;
    } else {
        for wanted in &options.arms {
            if ArmKind::of_arm_name(wanted).is_none() {
                return Err(KinematicsError::invalid(
                    file,
                    format!(
                        "unknown arm {wanted:?}: expected PSM1, PSM2, PSM3 or ECM; {}",
                        topic_list()
                    ),
                ));
            }
            let exact = with_joints.iter().find(|a| **a == wanted.as_str());
            let arm = exact.or_else(|| with_joints.iter().find(|a| a.eq_ignore_ascii_case(wanted)));
            let Some(&arm) = arm else {
                return Err(KinematicsError::invalid(
                    file,
                    format!(
                        "no joint topic for {wanted} (expected /{wanted}/measured_js, /dvrk/{wanted}/state_joint_current \
                         or /dvrk/{wanted}/position_joint_current); {}",
                        topic_list()
                    ),
                ));
            };
            if !arms.contains(&arm) {
                arms.push(arm);
            }
        }
    }
    let mut plans = Vec::new();
    for arm in arms {
        let Some(kind) = ArmKind::of_arm_name(arm) else {
            continue;
        };
        let entries = found.get(arm).map(Vec::as_slice).unwrap_or_default();
        let Some(&(generation, _, joints)) = entries
            .iter()
            .filter(|(_, r, _)| *r == Role::Joints)
            .min_by_key(|(g, _, t)| (*g, *t))
        else {
            continue;
        };
        let jaw = entries
            .iter()
            .find(|(g, r, _)| *g == generation && *r == Role::Jaw)
            .map(|(_, _, t)| t.to_string());
        plans.push(ArmPlan {
            arm: arm.to_string(),
            kind,
            joints: joints.to_string(),
            jaw,
        });
    }
    Ok(plans)
}

/// The arms' series: plans the topics, checks their types, reads and decodes their messages.
pub(super) fn read_series(
    container: &Container,
    options: &BagOptions,
    with_jaw: bool,
) -> Result<Vec<ArmSeries>> {
    let file = container.file();
    let topics = container.topics()?;
    let names: BTreeSet<String> = topics.iter().map(|t| t.topic.clone()).collect();
    let plans = plan_arms(&names, options, &file)?;
    let mut wanted: BTreeMap<String, String> = BTreeMap::new();
    // topic → (arm index, role)
    let mut route: HashMap<String, (usize, Role)> = HashMap::new();
    let mut arms: Vec<ArmSeries> = Vec::new();
    for plan in &plans {
        let jaw = plan.jaw.as_ref().filter(|_| with_jaw);
        route.insert(plan.joints.clone(), (arms.len(), Role::Joints));
        wanted.insert(plan.joints.clone(), JOINT_STATE_TYPE.to_string());
        if let Some(j) = jaw {
            route.insert(j.clone(), (arms.len(), Role::Jaw));
            wanted.insert(j.clone(), JOINT_STATE_TYPE.to_string());
        }
        arms.push(ArmSeries {
            arm: plan.arm.clone(),
            kind: plan.kind,
            joints: TopicSeries::new(&file, &plan.joints, Role::Joints, plan.kind),
            jaw: jaw.map(|j| TopicSeries::new(&file, j, Role::Jaw, plan.kind)),
        });
    }
    for t in &topics {
        if wanted.contains_key(&t.topic) && t.msg_type != JOINT_STATE_TYPE {
            return Err(KinematicsError::parse(
                &file,
                format!(
                    "topic {} holds {} messages, expected {JOINT_STATE_TYPE}",
                    t.topic, t.msg_type
                ),
            ));
        }
    }
    let use_record_time = options.use_record_time;
    container.visit(&wanted, &mut |topic, encoding, data, record_ns| {
        let Some(&(i, role)) = route.get(topic) else {
            return Ok(());
        };
        let Some(arm) = arms.get_mut(i) else {
            return Ok(());
        };
        let series = match role {
            Role::Joints => &mut arm.joints,
            Role::Jaw => match arm.jaw.as_mut() {
                Some(j) => j,
                None => return Ok(()),
            },
        };
        let location = format!("{file}: topic {topic}, message {}", series.len() + 1);
        let msg = rosmsg::decode_joint_state_as(encoding, data, &location)?;
        let stamp = msg.stamp_ns();
        let time = if use_record_time || stamp == 0 {
            record_ns
        } else {
            stamp
        };
        series.push(&msg, time, &location)
    })?;
    for arm in &mut arms {
        for s in std::iter::once(&mut arm.joints).chain(arm.jaw.as_mut()) {
            if s.is_empty() {
                return Err(KinematicsError::parse(
                    &file,
                    format!("topic {} has no messages", s.topic()),
                ));
            }
            s.finish();
        }
    }
    Ok(arms)
}
