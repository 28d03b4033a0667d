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
    Preset { name: "grey-ramp", description: "grey rising with s, opacity 0 to 0.3", points: GREY_RAMP },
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

/// A built-in preset from 3D Slicer's volume-rendering presets
/// (`Modules/Loadable/VolumeRendering/Resources/presets.xml`), positions in
/// data values (Hounsfield units for CT, after the file's rescale): the
/// `colorTransfer` and `scalarOpacity` attributes as Slicer writes them, a
/// count followed by `(x, r, g, b)` resp. `(x, α)` groups.
#[derive(Clone, Copy, Debug)]
pub struct DataPreset {
    /// Slicer's name (`CT-Bone`, `MR-Default`, ...).
    pub name: &'static str,
    /// Slicer's `colorTransfer`.
    pub colour: &'static str,
    /// Slicer's `scalarOpacity`.
    pub opacity: &'static str,
}

/// Slicer's CT and MR presets (not DTI-FA, whose values are fractions).
/// Their gradient opacity is 1 throughout, so the scalar opacity alone
/// gives Slicer's classification; the cardiac and coronary variants 2 and
/// 3 are left out to keep the list short.
static DATA_PRESETS: [DataPreset; 18] = [
    DataPreset { name: "CT-AAA", colour: "24 -3024 0 0 0 143.556 0.615686 0.356863 0.184314 166.222 0.882353 0.603922 0.290196 214.389 1 1 1 419.736 1 0.937033 0.954531 3071 0.827451 0.658824 1", opacity: "12 -3024 0 143.556 0 166.222 0.686275 214.389 0.696078 419.736 0.833333 3071 0.803922" },
    DataPreset { name: "CT-Bone", colour: "16 -3024 0 0 0 -16.4458 0.729412 0.254902 0.301961 641.385 0.905882 0.815686 0.552941 3071 1 1 1", opacity: "8 -3024 0 -16.4458 0 641.385 0.715686 3071 0.705882" },
    DataPreset { name: "CT-Bones", colour: "20 -1000 0.3 0.3 1 -488 0.3 1 0.3 463.28 1 0 0 659.15 1 0.912535 0.0374849 953 1 0.3 0.3", opacity: "8 -1000 0 152.19 0 278.93 0.190476 952 0.2" },
    DataPreset { name: "CT-Cardiac", colour: "24 -3024 0 0 0 -77.6875 0.54902 0.25098 0.14902 94.9518 0.882353 0.603922 0.290196 179.052 1 0.937033 0.954531 260.439 0.615686 0 0 3071 0.827451 0.658824 1", opacity: "12 -3024 0 -77.6875 0 94.9518 0.285714 179.052 0.553571 260.439 0.848214 3071 0.875" },
    DataPreset { name: "CT-Chest-Contrast-Enhanced", colour: "20 -3024 0 0 0 67.0106 0.54902 0.25098 0.14902 251.105 0.882353 0.603922 0.290196 439.291 1 0.937033 0.954531 3071 0.827451 0.658824 1", opacity: "10 -3024 0 67.0106 0 251.105 0.446429 439.291 0.625 3071 0.616071" },
    DataPreset { name: "CT-Chest-Vessels", colour: "20 -3024 0 0 0 -1278.35 0.54902 0.25098 0.14902 22.8277 0.882353 0.603922 0.290196 439.291 1 0.937033 0.954531 3071 0.827451 0.658824 1", opacity: "10 -3024 0 -1278.35 0 22.8277 0.428571 439.291 0.625 3071 0.616071" },
    DataPreset { name: "CT-Coronary-Arteries", colour: "24 -2048 0 0 0 136.47 0 0 0 159.215 0.159804 0.159804 0.159804 318.43 0.764706 0.764706 0.764706 478.693 1 1 1 3661 1 1 1", opacity: "12 -2048 0 136.47 0 159.215 0.258929 318.43 0.571429 478.693 0.776786 3661 1" },
    DataPreset { name: "CT-Fat", colour: "36 -1000 0.3 0.3 1 -497.5 0.3 1 0.3 -99 0 0 1 -76.946 0 1 0 -65.481 0.835431 0.888889 0.0165387 83.89 1 0 0 463.28 1 0 0 659.15 1 0.912535 0.0374849 2952 1 0.300267 0.299886", opacity: "14 -1000 0 -100 0 -99 0.15 -60 0.15 -59 0 101.2 0 952 0" },
    DataPreset { name: "CT-Liver-Vasculature", colour: "28 -2048 0 0 0 149.113 0 0 0 157.884 0.501961 0.25098 0 339.96 0.695386 0.59603 0.36886 388.526 0.854902 0.85098 0.827451 1197.95 1 1 1 3661 1 1 1", opacity: "14 -2048 0 149.113 0 157.884 0.482143 339.96 0.660714 388.526 0.830357 1197.95 0.839286 3661 0.848214" },
    DataPreset { name: "CT-Lung", colour: "24 -1000 0.3 0.3 1 -600 0 0 1 -530 0.134704 0.781726 0.0724558 -460 0.929244 1 0.109473 -400 0.888889 0.254949 0.0240258 2952 1 0.3 0.3", opacity: "12 -1000 0 -600 0 -599 0.15 -400 0.15 -399 0 2952 0" },
    DataPreset { name: "CT-MIP", colour: "16 -3024 0 0 0 -637.62 1 1 1 700 1 1 1 3071 1 1 1", opacity: "8 -3024 0 -637.62 0 700 1 3071 1" },
    DataPreset { name: "CT-Muscle", colour: "20 -3024 0 0 0 -155.407 0.54902 0.25098 0.14902 217.641 0.882353 0.603922 0.290196 419.736 1 0.937033 0.954531 3071 0.827451 0.658824 1", opacity: "10 -3024 0 -155.407 0 217.641 0.676471 419.736 0.833333 3071 0.803922" },
    DataPreset { name: "CT-Pulmonary-Arteries", colour: "28 -2048 0 0 0 -568.625 0 0 0 -364.081 0.396078 0.301961 0.180392 -244.813 0.611765 0.352941 0.0705882 18.2775 0.843137 0.0156863 0.156863 447.798 0.752941 0.752941 0.752941 3592.73 1 1 1", opacity: "14 -2048 0 -568.625 0 -364.081 0.0714286 -244.813 0.401786 18.2775 0.607143 447.798 0.830357 3592.73 0.839286" },
    DataPreset { name: "CT-Soft-Tissue", colour: "20 -2048 0 0 0 -167.01 0 0 0 -160 0.0556356 0.0556356 0.0556356 240 1 1 1 3661 1 1 1", opacity: "10 -2048 0 -167.01 0 -160 1 240 1 3661 1" },
    DataPreset { name: "MR-Angio", colour: "24 -2048 0 0 0 151.354 0 0 0 158.279 0.74902 0.376471 0 190.112 1 0.866667 0.733333 200.873 0.937255 0.937255 0.937255 3661 1 1 1", opacity: "12 -2048 0 151.354 0 158.279 0.4375 190.112 0.580357 200.873 0.732143 3661 0.741071" },
    DataPreset { name: "MR-Default", colour: "24 0 0 0 0 20 0.168627 0 0 40 0.403922 0.145098 0.0784314 120 0.780392 0.607843 0.380392 220 0.847059 0.835294 0.788235 1024 1 1 1", opacity: "12 0 0 20 0 40 0.15 120 0.3 220 0.375 1024 0.5" },
    DataPreset { name: "MR-MIP", colour: "16 0 1 1 1 98.3725 1 1 1 416.637 1 1 1 2800 1 1 1", opacity: "8 0 0 98.3725 0 416.637 1 2800 1" },
    DataPreset { name: "MR-T2-Brain", colour: "16 0 0 0 0 98.7223 0.956863 0.839216 0.192157 412.406 0 0.592157 0.807843 641 1 1 1", opacity: "10 0 0 36.05 0 218.302 0.171429 412.406 1 641 1" },
];

/// The numbers of a Slicer attribute after its count, checked against
/// the count and the group width.
fn slicer_numbers(attr: &str, width: usize) -> Option<Vec<f64>> {
    let mut it = attr.split_ascii_whitespace().map(str::parse::<f64>);
    let count = it.next()?.ok()? as usize;
    let nums: Vec<f64> = it.collect::<Result<_, _>>().ok()?;
    (nums.len() == count && count.is_multiple_of(width) && count > 0).then_some(nums)
}

impl DataPreset {
    /// The preset for values normalised with `lo, hi`: its data-value
    /// positions mapped to `s` (SPEC 1), merged as ParaView colour maps are.
    pub fn tf(&self, lo: f64, hi: f64) -> Result<TransferFunction, super::TfError> {
        let bad = || super::TfError::Format(format!("built-in preset {} is malformed", self.name));
        let colour = slicer_numbers(self.colour, 4).ok_or_else(bad)?;
        let opacity = slicer_numbers(self.opacity, 2).ok_or_else(bad)?;
        super::parse::from_data_breaks(
            colour.chunks(4).map(|c| (c[0], [c[1], c[2], c[3]])).collect(),
            opacity.chunks(2).map(|c| (c[0], c[1])).collect(),
            lo,
            hi,
        )
    }
}

/// Slicer's presets, in data values.
pub fn data_presets() -> &'static [DataPreset] {
    &DATA_PRESETS
}

/// A grey ramp over a window of data values, as a radiologist's window and
/// level set one: black and transparent at `level - width/2`, white with
/// opacity 1 at `level + width/2`, constant beyond; mapped with `lo, hi`.
pub fn window_level(width: f64, level: f64, lo: f64, hi: f64) -> Result<TransferFunction, super::TfError> {
    if !(width.is_finite() && width > 0.0 && level.is_finite()) {
        return Err(super::TfError::Format(format!(
            "a window needs a finite width > 0 and a finite level (got width {width}, level {level})"
        )));
    }
    let (a, b) = (level - width / 2.0, level + width / 2.0);
    super::parse::from_data_breaks(vec![(a, [0.0; 3]), (b, [1.0; 3])], vec![(a, 0.0), (b, 1.0)], lo, hi)
}

/// Where a named preset's positions live.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PresetUnits {
    /// Normalised scalars `s` (ocray's own, and `auto`).
    S,
    /// Data values, mapped with `lo, hi` (Slicer's).
    Data,
}

impl PresetUnits {
    /// `s` or `data`, as listings print it.
    pub fn name(self) -> &'static str {
        match self {
            PresetUnits::S => "s",
            PresetUnits::Data => "data",
        }
    }
}

/// What `auto` is (the TF chosen from the histogram).
pub const AUTO_DESCRIPTION: &str =
    "chosen from the volume's histogram (the default for a volume): background transparent";

/// Every name `--tf-preset` takes, in listing order (`auto`, ocray's own,
/// then Slicer's), with a line on each and its units: the one list the
/// CLI, its messages and the Python module show.
pub fn catalogue() -> Vec<(&'static str, &'static str, PresetUnits)> {
    let own = PRESETS.iter().map(|p| (p.name, p.description, PresetUnits::S));
    let slicer = DATA_PRESETS
        .iter()
        .map(|p| (p.name, "3D Slicer's preset, positions in data values (HU for CT)", PresetUnits::Data));
    std::iter::once(("auto", AUTO_DESCRIPTION, PresetUnits::S)).chain(own).chain(slicer).collect()
}
