//! The convolution shapes of the CPU benches (`kernels.rs`, `roofline.rs`): one list, in one place, and the
//! layer of a shape.

use candle_core::{DType, Device, Var};
use kinseg_model::layers::{conv2d, conv_transpose2d, Conv};

/// One convolution of the networks at 256×320, width 1.0 (batch 2 in the benches).
pub struct Case {
    pub name: &'static str,
    pub transposed: bool,
    pub cin: usize,
    pub cout: usize,
    pub k: usize,
    pub stride: usize,
    pub pad: usize,
    pub hw: (usize, usize),
}

/// The shapes both benches time (`kernels`: against candle's own kernels; `roofline`: against the gemm peak).
pub const CASES: &[Case] = &[
    // VGG / TernausNet decoder 3×3 at 128×160 (SPEC §7's reference conv).
    Case {
        name: "conv3x3_64to64_128x160",
        transposed: false,
        cin: 64,
        cout: 64,
        k: 3,
        stride: 1,
        pad: 1,
        hw: (128, 160),
    },
    // TernausNet conv3b-like 3×3 256→256 at 64×80.
    Case {
        name: "conv3x3_256to256_64x80",
        transposed: false,
        cin: 256,
        cout: 256,
        k: 3,
        stride: 1,
        pad: 1,
        hw: (64, 80),
    },
    // ResNet bottleneck 1×1 256→64 at 64×80.
    Case {
        name: "conv1x1_256to64_64x80",
        transposed: false,
        cin: 256,
        cout: 64,
        k: 1,
        stride: 1,
        pad: 0,
        hw: (64, 80),
    },
    // ResNet stem 7×7/2 3→64 at 256×320.
    Case {
        name: "conv7x7s2_3to64_256x320",
        transposed: false,
        cin: 3,
        cout: 64,
        k: 7,
        stride: 2,
        pad: 3,
        hw: (256, 320),
    },
    // ResNet layer2 entry 3×3/2 128→128 at 64×80.
    Case {
        name: "conv3x3s2_128to128_64x80",
        transposed: false,
        cin: 128,
        cout: 128,
        k: 3,
        stride: 2,
        pad: 1,
        hw: (64, 80),
    },
    // TernausNet dec2 ConvT k4 s2 p1 128→32 from 128×160.
    Case {
        name: "convT4s2_128to32_128x160",
        transposed: true,
        cin: 128,
        cout: 32,
        k: 4,
        stride: 2,
        pad: 1,
        hw: (128, 160),
    },
    // RASNet head ConvT k3 s2 256→32 from 128×160.
    Case {
        name: "convT3s2_256to32_128x160",
        transposed: true,
        cin: 256,
        cout: 32,
        k: 3,
        stride: 2,
        pad: 0,
        hw: (128, 160),
    },
];

impl Case {
    /// The shape's layer (kinseg's own `conv2d` with bias, or `conv_transpose2d`) and its variables.
    pub fn layer(&self) -> (Conv, Vec<Var>) {
        let vm = candle_nn::VarMap::new();
        let vb = candle_nn::VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
        let l = if self.transposed {
            conv_transpose2d(
                self.cin,
                self.cout,
                self.k,
                self.stride,
                self.pad,
                vb.pp("l"),
            )
        } else {
            conv2d(
                self.cin,
                self.cout,
                self.k,
                self.stride,
                self.pad,
                true,
                vb.pp("l"),
            )
        }
        .expect("layer");
        (l, vm.all_vars())
    }
}
