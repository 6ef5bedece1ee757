//! kinseg-render: the endoscope camera model, the Large Needle Driver geometry and the CPU rasteriser that draws
//! simulated tool masks from kinematics (SPEC §2–3). Built under its own issue; this crate is the place for it.
