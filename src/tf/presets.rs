//! Built-in transfer functions, positions in `s`. The values are copied
//! into the code (not read from `../shared` at run time) so the binary is
//! self-contained; tests check them against the files they come from.

use super::{ControlPoint, TransferFunction};

/// A named built-in transfer function.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// The name the CLI takes (`--tf NAME`).
    pub name: &'static str,
    /// One line on what it is for, for `--help` and listings.
    pub description: &'static str,
    /// Control points `[s, r, g, b, a]`, sorted by `s`.
    pub points: &'static [[f64; 5]],
}

impl Preset {
    /// The preset as a transfer function; `None` only if its points were
    /// invalid, which the tests rule out.
    pub fn tf(&self) -> Option<TransferFunction> {
        let points = self.points.iter().map(|p| ControlPoint { s: p[0], rgba: [p[1], p[2], p[3], p[4]] }).collect();
        TransferFunction::from_points(points).ok()
    }
}

/// `conformance/tfs/ramp.json`: grey rising with `s`, opacity to 0.3.
const GREY_RAMP: &[[f64; 5]] = &[[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 0.3]];

/// `conformance/tfs/phantom.json`.
const PHANTOM: &[[f64; 5]] = &[
    [0.00, 0.0, 0.0, 0.0, 0.00],
    [0.25, 0.0, 0.0, 0.0, 0.00],
    [0.39, 0.3, 0.6, 1.0, 0.06],
    [0.50, 0.3, 0.6, 1.0, 0.00],
    [0.65, 0.0, 0.0, 0.0, 0.00],
    [0.78, 1.0, 0.4, 0.2, 0.60],
    [1.00, 1.0, 0.4, 0.2, 0.60],
];

/// `conformance/tfs/ct.json`: for 12-bit CT normalised by its min..max
/// (air transparent below 0.22, faint skin near 0.3, bone from 0.55).
const CT_BONE: &[[f64; 5]] = &[
    [0.00, 0.0, 0.0, 0.0, 0.00],
    [0.22, 0.0, 0.0, 0.0, 0.00],
    [0.30, 0.85, 0.55, 0.45, 0.03],
    [0.42, 0.80, 0.45, 0.40, 0.00],
    [0.55, 0.95, 0.90, 0.80, 0.25],
    [1.00, 1.00, 1.00, 1.00, 0.85],
];

/// `conformance/tfs/brain.json` (= `peers/tfs/brain.json`).
const MRI_BRAIN: &[[f64; 5]] = &[
    [0.00, 0.00, 0.00, 0.00, 0.000],
    [0.20, 0.00, 0.00, 0.00, 0.000],
    [0.40, 0.55, 0.25, 0.15, 0.010],
    [0.62, 0.95, 0.70, 0.55, 0.030],
    [0.72, 0.90, 0.85, 0.75, 0.015],
    [0.85, 1.00, 1.00, 0.95, 0.150],
    [1.00, 1.00, 1.00, 1.00, 0.400],
];

/// `peers/tfs/engine.json` (the peers' benchmark TF; the conformance
/// suite's `engine.json` is a different one).
const ENGINE: &[[f64; 5]] = &[
    [0.00, 0.00, 0.00, 0.00, 0.000],
    [0.35, 0.00, 0.00, 0.00, 0.000],
    [0.50, 0.70, 0.72, 0.78, 0.008],
    [0.62, 0.75, 0.78, 0.85, 0.015],
    [0.70, 0.90, 0.75, 0.45, 0.080],
    [0.80, 1.00, 0.60, 0.25, 0.400],
    [1.00, 1.00, 0.95, 0.80, 0.800],
];

static PRESETS: [Preset; 5] = [
    Preset {
        name: "grey-ramp",
        description: "grey rising with s, opacity 0 to 0.3 (the default for a volume)",
        points: GREY_RAMP,
    },
    Preset { name: "phantom", description: "the built-in phantom's TF (the default scene)", points: PHANTOM },
    Preset {
        name: "ct-bone",
        description: "CT normalised by min..max: transparent air, faint skin, opaque white bone",
        points: CT_BONE,
    },
    Preset {
        name: "mri-brain",
        description: "T1 MRI of a head: dark background, warm grey and white matter",
        points: MRI_BRAIN,
    },
    Preset {
        name: "engine",
        description: "the CT engine block: bluish casing, orange-white dense parts",
        points: ENGINE,
    },
];

/// Every preset, in the order listings show them.
pub fn presets() -> &'static [Preset] {
    &PRESETS
}

/// The preset called `name` as a transfer function, `None` if there is none.
pub fn preset(name: &str) -> Option<TransferFunction> {
    PRESETS.iter().find(|p| p.name == name).and_then(Preset::tf)
}
