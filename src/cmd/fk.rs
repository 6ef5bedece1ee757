//! `kinseg fk`: forward kinematics of a PSM or the ECM (placeholder module replaced below in this commit series).
