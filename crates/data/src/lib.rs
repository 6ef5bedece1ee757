//! kinseg-data: dataset layouts and manifests, preprocessing (crop, resize to 256×320), fBm smoke and the
//! synthetic dVRK dataset generator (SPEC §4). Built under its own issue; this crate is the place for it.
