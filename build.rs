//! Compiles `glsl/*.comp` to SPIR-V with shaderc at build time. `#include`
//! resolves against `glsl/` (the pure-function libraries in `glsl/lib/`).
//! A GLSL error fails the build with the compiler's message.

use std::path::{Path, PathBuf};

fn main() {
    let glsl = Path::new("glsl");
    println!("cargo:rerun-if-changed=glsl");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let compiler = shaderc::Compiler::new().expect("shaderc compiler");
    let mut shaders: Vec<PathBuf> = std::fs::read_dir(glsl)
        .expect("glsl/ folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "comp"))
        .collect();
    shaders.sort();
    for path in shaders {
        let source = std::fs::read_to_string(&path).expect("readable shader");
        let mut opts = shaderc::CompileOptions::new().expect("shaderc options");
        opts.set_target_env(shaderc::TargetEnv::Vulkan, shaderc::EnvVersion::Vulkan1_2 as u32);
        opts.set_optimization_level(shaderc::OptimizationLevel::Performance);
        opts.set_warnings_as_errors();
        opts.set_include_callback(|name, _kind, _from, _depth| {
            let p = glsl.join(name);
            match std::fs::read_to_string(&p) {
                Ok(content) => Ok(shaderc::ResolvedInclude { resolved_name: p.display().to_string(), content }),
                Err(e) => Err(format!("{}: {e}", p.display())),
            }
        });
        let name = path.display().to_string();
        match compiler.compile_into_spirv(&source, shaderc::ShaderKind::Compute, &name, "main", Some(&opts)) {
            Ok(art) => {
                let stem = path.file_stem().and_then(|s| s.to_str()).expect("utf-8 shader name");
                std::fs::write(out.join(format!("{stem}.spv")), art.as_binary_u8()).expect("write SPIR-V");
            }
            Err(e) => {
                eprintln!("{e}");
                panic!("GLSL compilation failed: {name}");
            }
        }
    }
}
