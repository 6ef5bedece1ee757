//! The registered networks and [`ModelKind`], the small copyable handle over one of them. Adding a network:
//! one file implementing [`Architecture`] and one line in [`ARCHITECTURES`].

use std::fmt;
use std::hash::{Hash, Hasher};
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::arch::Architecture;
use crate::dual::DualArch;
use crate::dual_vgg::DualVggArch;
use crate::error::{ModelError, Result};
use crate::rasnet::RasNetArch;
use crate::ternausnet::TernausNet11Arch;

/// Every network the CLI and checkpoints know by name, in the order they are listed to users.
pub static ARCHITECTURES: &[&dyn Architecture] = &[
    &TernausNet11Arch,
    &RasNetArch,
    &DualArch::DEFAULT,
    &DualArch::PAPER,
    &DualVggArch,
];

/// The registered networks ([`ARCHITECTURES`]).
pub fn architectures() -> &'static [&'static dyn Architecture] {
    ARCHITECTURES
}

/// Which network: a handle over an [`Architecture`] (registered, or defined outside the crate). Compared,
/// hashed and serialised by name (the lowercase name string, as checkpoints record it).
#[derive(Clone, Copy)]
pub struct ModelKind(&'static dyn Architecture);

impl ModelKind {
    /// TernausNet-11 (VGG-11 U-Net), frames only.
    pub const TERNAUSNET11: Self = Self(&TernausNet11Arch);
    /// RASNet (ResNet-50, attention fusion decoder), frames only.
    pub const RASNET: Self = Self(&RasNetArch);
    /// The paper's dual-branch network: frames and simulated masks.
    pub const DUAL: Self = Self(&DualArch::DEFAULT);
    /// The paper's dual network, without the mask path ("dual-paper").
    pub const DUAL_PAPER: Self = Self(&DualArch::PAPER);
    /// The dual network's sim branch on TernausNet-11 ("dual-vgg").
    pub const DUAL_VGG: Self = Self(&DualVggArch);

    /// The handle of `arch` (registered or not).
    pub const fn of(arch: &'static dyn Architecture) -> Self {
        Self(arch)
    }

    /// The architecture.
    pub fn architecture(self) -> &'static dyn Architecture {
        self.0
    }

    /// The CLI / checkpoint name.
    pub fn as_str(self) -> &'static str {
        self.0.name()
    }

    /// Whether the network takes the simulated mask as a second input.
    pub fn needs_sim_mask(self) -> bool {
        self.0.needs_sim_mask()
    }

    /// Whether the network has batch norm (training then needs batches of at least 2).
    pub fn has_batch_norm(self) -> bool {
        self.0.has_batch_norm()
    }

    /// The registered image-only network with the same image encoder and decoder as this mask reader
    /// ([`Architecture::image_only_twin`]).
    pub fn image_only_twin(self) -> Option<Self> {
        self.0.image_only_twin().and_then(Self::lookup_exact)
    }

    /// Checks an input size H×W (px) against the network's rule ([`Architecture::check_input_size`]).
    pub fn check_input_size(self, height: usize, width: usize) -> Result<()> {
        self.0.check_input_size(height, width)
    }

    /// The registered network named `name` (or one of its aliases).
    pub fn lookup(name: &str) -> Option<Self> {
        ARCHITECTURES
            .iter()
            .find(|a| a.name() == name || a.aliases().contains(&name))
            .map(|&a| Self(a))
    }

    /// The registered network whose name (not alias) is exactly `name`: how checkpoints are read.
    pub(crate) fn lookup_exact(name: &str) -> Option<Self> {
        ARCHITECTURES
            .iter()
            .find(|a| a.name() == name)
            .map(|&a| Self(a))
    }
}

impl PartialEq for ModelKind {
    fn eq(&self, other: &Self) -> bool {
        self.as_str() == other.as_str()
    }
}

impl Eq for ModelKind {}

impl Hash for ModelKind {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.as_str().hash(state);
    }
}

/// As the former enum's derived `Debug`: the name with its first letter upper-case (`Ternausnet11`).
impl fmt::Debug for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = self.as_str();
        let mut chars = name.chars();
        if let Some(first) = chars.next() {
            write!(f, "{}{}", first.to_uppercase(), chars.as_str())
        } else {
            Ok(())
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The registered networks' names, in [`ARCHITECTURES`]' order.
pub fn names() -> Vec<&'static str> {
    ARCHITECTURES.iter().map(|a| a.name()).collect()
}

/// The registry's names, for messages: "ternausnet11, rasnet, dual, dual-paper or dual-vgg".
pub(crate) fn registered_names() -> String {
    let names = names();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        Some((last, _)) => (*last).to_string(),
        None => String::new(),
    }
}

impl FromStr for ModelKind {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self> {
        Self::lookup(s).ok_or_else(|| {
            ModelError::Input(format!(
                "unknown model {s:?}; expected {}",
                registered_names()
            ))
        })
    }
}

impl Serialize for ModelKind {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for ModelKind {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        // Exactly the names a checkpoint records (not the parsing aliases), as the former enum accepted.
        Self::lookup_exact(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "unknown model {name:?}; expected {}",
                registered_names()
            ))
        })
    }
}
