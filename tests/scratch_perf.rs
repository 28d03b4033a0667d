use ocray::correction::Correction;
use ocray::cpu::CpuBackend;
use ocray::render::{Backend, RenderParams};
use ocray::tf::{ControlPoint, TransferFunction};
use ocray::volume::{load, DType, LoadOptions};
#[test]
fn perf() {
    let vol = load(
        std::path::Path::new("../shared/data/engine_256x256x128_uint8.raw"),
        &LoadOptions { dims: Some([256, 256, 128]), dtype: Some(DType::U8), ..Default::default() },
    )
    .unwrap();
    let pts: Vec<[f64; 5]> =
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string("../shared/peers/tfs/engine.json").unwrap())
            .unwrap()["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                let a = p.as_array().unwrap();
                [0, 1, 2, 3, 4].map(|i| a[i].as_f64().unwrap())
            })
            .collect();
    let tf = TransferFunction::from_points(
        pts.iter().map(|p| ControlPoint { s: p[0], rgba: [p[1], p[2], p[3], p[4]] }).collect(),
    )
    .unwrap();
    let mut be = CpuBackend::new();
    for mode in Correction::ALL {
        for shading in [false, true] {
            let p = RenderParams { oversample: 5, correction: mode, shading, ..Default::default() };
            be.render(&vol, &tf, &p).unwrap();
            let t = std::time::Instant::now();
            let mut f = None;
            for _ in 0..5 {
                f = Some(be.render(&vol, &tf, &p).unwrap());
            }
            let f = f.unwrap();
            eprintln!(
                "{mode} shading={shading}: {:.4} s/frame, {:.3e} samples/s skipped {}",
                t.elapsed().as_secs_f64() / 5.0,
                f.stats.samples as f64 / (t.elapsed().as_secs_f64() / 5.0),
                f.stats.cells_skipped
            );
        }
    }
}
