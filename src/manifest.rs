//! Batch manifests: `{"defaults": {...}, "jobs": [{...}, ...]}` parsed,
//! merged with the defaults, expanded over the lists they hold, and turned
//! into the command lines of `render` / `compare`, with the output names'
//! templates filled in. Everything here needs no volume or TF file, so a
//! bad manifest is refused before anything renders.

use serde_json::{Map, Value};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// Keys whose values are lists themselves: for these only a list of lists
/// expands a job.
const LIST_VALUED: [&str; 11] =
    ["output", "dims", "spacing", "background", "view-dir", "up", "size", "eye", "look-at", "crop", "crop-ras"];

/// Keys whose values are lists of lists (`clip`: a list of planes, each a
/// list of six numbers): only a list of those expands a job.
const LISTS_VALUED: [&str; 1] = ["clip"];

/// Options of which a job gives one: each group's members exclude each other.
const RIVALS: [&[&[&str]]; 3] = [
    &[&["tf", "tf-name", "tf-rescale"], &["tf-preset"], &["window", "level"]],
    &[&["view"], &["view-dir"], &["azimuth", "elevation"]],
    &[&["N"], &["oversample"]],
];

/// Options that belong to the whole batch, not to a job.
const BATCH_LEVEL: [&str; 4] = ["json", "profile", "trace", "help"];

/// Most jobs one manifest may expand to (a typo in a product must not
/// queue millions of renders).
pub const MAX_JOBS: usize = 100_000;

/// Which command a job runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JobCommand {
    /// `ocray render`.
    Render,
    /// `ocray compare` (the Figure 5 / 7 panel).
    Compare,
}

/// How an option of the job's command takes its value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Takes {
    /// A switch: `true` gives it, `false` leaves it out.
    Flag,
    /// One value.
    One,
    /// Several values (`--dims X Y Z`).
    Many,
    /// One value each time it is given (`--clip P --clip Q`): a list of
    /// lists gives it once per inner list.
    Repeated,
}

/// The options a command accepts: long name (or one-letter short name,
/// which maps to its long name) → how it takes values.
pub trait Options {
    /// The long name and kind of the option called `key`, if any.
    fn lookup(&self, command: JobCommand, key: &str) -> Option<(String, Takes)>;
}

/// One expanded job: its command line and what its outputs and summary need.
#[derive(Clone, Debug)]
pub struct Job {
    /// Position in the expanded list (0-based), as the summary reports it.
    pub index: usize,
    /// The command.
    pub command: JobCommand,
    /// The volume file, resolved against the manifest's folder.
    pub volume: Option<PathBuf>,
    /// The output files, templates filled in and resolved.
    pub outputs: Vec<PathBuf>,
    /// The job's fields after expansion (for the summary), in order.
    pub fields: Map<String, Value>,
    /// `argv` for the command's parser (a program name first).
    pub args: Vec<OsString>,
}

/// Why a manifest is refused: one line naming the job and the field.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ManifestError(pub String);

fn bad(msg: impl std::fmt::Display) -> ManifestError {
    ManifestError(msg.to_string())
}

/// Parses and expands a manifest's text; `base` is its folder.
pub fn parse(text: &str, base: &Path, options: &dyn Options) -> Result<Vec<Job>, ManifestError> {
    // ParaView-style trailing commas are not JSON: the manifest is strict.
    let root: Value = serde_json::from_str(text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let Value::Object(root) = root else {
        return Err(bad("the manifest must be a JSON object with \"jobs\" (and optional \"defaults\")"));
    };
    for k in root.keys() {
        if k != "defaults" && k != "jobs" {
            return Err(bad(format!("unknown top-level field '{k}': use \"defaults\" and \"jobs\"")));
        }
    }
    let defaults = match root.get("defaults") {
        None => Map::new(),
        Some(Value::Object(m)) => m.clone(),
        Some(_) => return Err(bad("\"defaults\" must be an object")),
    };
    let jobs = match root.get("jobs") {
        Some(Value::Array(a)) if !a.is_empty() => a,
        Some(Value::Array(_)) => return Err(bad("\"jobs\" is empty")),
        Some(_) => return Err(bad("\"jobs\" must be a list of objects")),
        None => return Err(bad("the manifest has no \"jobs\"")),
    };
    let mut out = vec![];
    for (n, job) in jobs.iter().enumerate() {
        let Value::Object(job) = job else {
            return Err(bad(format!("jobs[{n}] must be an object")));
        };
        let mut merged = defaults.clone();
        // A job's choice replaces the defaults' rival choices (its `tf`
        // replaces a default `tf-preset`, its `view-dir` a default `view`).
        for group in RIVALS {
            if let Some(mine) = group.iter().position(|keys| keys.iter().any(|k| job.contains_key(*k))) {
                for (i, keys) in group.iter().enumerate() {
                    if i != mine {
                        keys.iter().for_each(|k| {
                            merged.shift_remove(*k);
                        });
                    }
                }
            }
        }
        for (k, v) in job {
            merged.insert(k.clone(), v.clone());
        }
        for fields in expand(&merged).map_err(|m| bad(format!("jobs[{n}]: {m}")))? {
            let index = out.len();
            if index >= MAX_JOBS {
                return Err(bad(format!("the manifest expands to more than {MAX_JOBS} jobs")));
            }
            let job = build(index, fields, base, options).map_err(|m| bad(format!("jobs[{n}] (job {index}): {m}")))?;
            out.push(job);
        }
    }
    Ok(out)
}

/// The product of `fields` over every list that expands, first field
/// outermost.
fn expand(fields: &Map<String, Value>) -> Result<Vec<Map<String, Value>>, String> {
    let mut jobs = vec![Map::new()];
    for (k, v) in fields {
        let choices: Vec<&Value> = match v {
            // No planes at all is a job's own choice (`"clip": []`).
            Value::Array(items) if items.is_empty() && LISTS_VALUED.contains(&k.as_str()) => vec![v],
            Value::Array(items) if items.is_empty() => return Err(format!("field '{k}' is an empty list")),
            Value::Array(items) if LISTS_VALUED.contains(&k.as_str()) => {
                let nested = |x: &Value| x.as_array().is_some_and(|a| !a.is_empty() && a.iter().all(Value::is_array));
                if items.iter().all(nested) {
                    items.iter().collect()
                } else {
                    vec![v]
                }
            }
            Value::Array(items) if !LIST_VALUED.contains(&k.as_str()) => items.iter().collect(),
            // A list of lists of a list-valued key expands over its lists
            // (for `output`, a list of strings is one job's outputs).
            Value::Array(items) if items.iter().all(Value::is_array) => items.iter().collect(),
            other => vec![other],
        };
        if choices.len() > 1 && jobs.len().saturating_mul(choices.len()) > MAX_JOBS {
            return Err(format!("the lists expand to more than {MAX_JOBS} jobs"));
        }
        jobs = jobs
            .into_iter()
            .flat_map(|j| {
                choices.iter().map(move |c| {
                    let mut j = j.clone();
                    j.insert(k.clone(), (*c).clone());
                    j
                })
            })
            .collect();
    }
    Ok(jobs)
}

/// A scalar as command-line text.
fn scalar_text(k: &str, v: &Value) -> Result<String, String> {
    match v {
        Value::String(s) => Ok(s.clone()),
        Value::Number(n) => Ok(n.to_string()),
        Value::Bool(b) => Ok(if *b { "on" } else { "off" }.to_string()),
        Value::Array(_) => Err(format!("field '{k}' takes one value, not a list")),
        Value::Null | Value::Object(_) => Err(format!("field '{k}' has the wrong type (a string or a number)")),
    }
}

/// A list value joined with commas (`view-dir`, `up`, `size`, `background`).
fn joined(k: &str, v: &Value) -> Result<String, String> {
    match v {
        Value::Array(items) => {
            let parts: Result<Vec<String>, String> = items
                .iter()
                .map(|x| match x {
                    Value::Number(n) => Ok(n.to_string()),
                    Value::String(s) => Ok(s.clone()),
                    _ => Err(format!("field '{k}' must be a list of numbers")),
                })
                .collect();
            Ok(parts?.join(","))
        }
        other => scalar_text(k, other),
    }
}

/// A path field resolved against the manifest's folder.
fn resolve(base: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() || base == Path::new(".") {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// The stem of a volume file, without `.gz` and then its extension.
pub fn volume_stem(p: &Path) -> String {
    let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let name = name.strip_suffix(".gz").unwrap_or(&name);
    match name.rsplit_once('.') {
        Some((stem, _)) if !stem.is_empty() => stem.to_string(),
        _ => name.to_string(),
    }
}

/// Fills `{field}` in an output template from the job's fields (`{volume}`
/// is the volume's stem, `{index}` the job's index, `{N}` and
/// `{oversample}` name the same field, `{tf}` is the TF file's stem);
/// `{{` and `}}` are literal braces.
fn fill(template: &str, fields: &Map<String, Value>, index: usize) -> Result<String, String> {
    let mut out = String::new();
    let mut rest = template;
    while let Some(i) = rest.find(['{', '}']) {
        out.push_str(&rest[..i]);
        let c = rest.as_bytes()[i];
        let after = &rest[i + 1..];
        if after.as_bytes().first() == Some(&c) {
            out.push(c as char);
            rest = &after[1..];
            continue;
        }
        if c == b'}' {
            return Err(format!("output '{template}': a '}}' without its '{{' (write '}}}}' for a brace)"));
        }
        let end = after.find('}').ok_or_else(|| format!("output '{template}': a '{{' without its '}}'"))?;
        let name = &after[..end];
        let value = match name {
            "index" => index.to_string(),
            "volume" => match fields.get("volume") {
                Some(Value::String(v)) => volume_stem(Path::new(v)),
                _ => "phantom".to_string(),
            },
            "tf" => match fields.get("tf") {
                Some(Value::String(v)) => volume_stem(Path::new(v)),
                _ => return Err(format!("output '{template}': '{{tf}}' names no TF file of this job")),
            },
            _ => {
                let alias = match name {
                    "N" => "oversample",
                    "oversample" => "N",
                    other => other,
                };
                let v = fields.get(name).or_else(|| fields.get(alias)).ok_or_else(|| {
                    format!("output '{template}': the template names '{{{name}}}', which is not a field of this job")
                })?;
                match v {
                    Value::Bool(b) => b.to_string(),
                    other => joined(name, other)?,
                }
            }
        };
        if value.contains('/') {
            return Err(format!("output '{template}': field '{name}' = '{value}' would make a folder"));
        }
        out.push_str(&value);
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// One expanded job's command line.
fn build(index: usize, fields: Map<String, Value>, base: &Path, options: &dyn Options) -> Result<Job, String> {
    let command = match fields.get("command") {
        None => JobCommand::Render,
        Some(Value::String(c)) if c == "render" => JobCommand::Render,
        Some(Value::String(c)) if c == "compare" => JobCommand::Compare,
        Some(other) => return Err(format!("field 'command' = {other}: use \"render\" or \"compare\"")),
    };
    let mut args: Vec<OsString> = vec![OsString::from("ocray batch job")];
    let volume = match fields.get("volume") {
        Some(Value::String(v)) if !v.is_empty() => Some(resolve(base, v)),
        Some(_) => return Err("field 'volume' must be a file name".into()),
        None if command == JobCommand::Compare => return Err("a compare job needs a 'volume'".into()),
        None => None,
    };
    if let Some(v) = &volume {
        args.push(v.clone().into_os_string());
    }
    let outputs: Vec<String> = match fields.get("output") {
        Some(Value::String(s)) => vec![s.clone()],
        Some(Value::Array(items)) if items.iter().all(Value::is_string) => {
            items.iter().filter_map(|s| s.as_str().map(str::to_string)).collect()
        }
        Some(_) => return Err("field 'output' must be a file name or a list of them".into()),
        None => return Err("the job has no 'output'".into()),
    };
    if command == JobCommand::Compare && outputs.len() != 1 {
        return Err("a compare job writes one panel: give one 'output'".into());
    }
    let mut resolved = vec![];
    for o in &outputs {
        let name = fill(o, &fields, index)?;
        if name.is_empty() {
            return Err(format!("output '{o}' is empty"));
        }
        let p = resolve(base, &name);
        args.push(OsString::from("--output"));
        args.push(p.clone().into_os_string());
        resolved.push(p);
    }
    for (k, v) in &fields {
        if matches!(k.as_str(), "command" | "volume" | "output") {
            continue;
        }
        if BATCH_LEVEL.contains(&k.as_str()) {
            return Err(format!("field '{k}' belongs to the whole batch (ocray batch --{k}), not to a job"));
        }
        let (long, takes) = options.lookup(command, k).ok_or_else(|| {
            let what = if command == JobCommand::Compare { "compare" } else { "render" };
            format!("unknown field '{k}' (not an option of ocray {what})")
        })?;
        match takes {
            Takes::Flag => match v {
                Value::Bool(true) => args.push(OsString::from(format!("--{long}"))),
                Value::Bool(false) => {}
                _ => return Err(format!("field '{k}' takes true or false")),
            },
            Takes::Many => {
                let Value::Array(items) = v else {
                    return Err(format!("field '{k}' takes a list of numbers"));
                };
                args.push(OsString::from(format!("--{long}")));
                for x in items {
                    match x {
                        Value::Number(n) => args.push(OsString::from(n.to_string())),
                        _ => return Err(format!("field '{k}' takes a list of numbers")),
                    }
                }
            }
            Takes::Repeated => {
                let each: Vec<&Value> = match v {
                    Value::Array(items) if items.iter().all(Value::is_array) => items.iter().collect(),
                    other => vec![other],
                };
                for x in each {
                    args.push(OsString::from(format!("--{long}={}", joined(k, x)?)));
                }
            }
            Takes::One => {
                let mut text = joined(k, v)?;
                if k == "tf" {
                    text = resolve(base, &text).display().to_string();
                }
                args.push(OsString::from(format!("--{long}={text}")));
            }
        }
    }
    Ok(Job { index, command, volume, outputs: resolved, fields, args })
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Opts;
    impl Options for Opts {
        fn lookup(&self, _: JobCommand, key: &str) -> Option<(String, Takes)> {
            match key {
                "N" | "oversample" => Some(("oversample".into(), Takes::One)),
                "correction" | "view" | "view-dir" | "tf" => Some((key.into(), Takes::One)),
                "dims" => Some((key.into(), Takes::Many)),
                "clip" => Some((key.into(), Takes::Repeated)),
                "eye" | "crop" => Some((key.into(), Takes::One)),
                "rgba" => Some((key.into(), Takes::Flag)),
                _ => None,
            }
        }
    }

    fn jobs(text: &str) -> Result<Vec<Job>, ManifestError> {
        parse(text, Path::new("/m"), &Opts)
    }

    fn err(text: &str) -> String {
        match jobs(text) {
            Err(ManifestError(m)) => m,
            other => panic!("expected an error, got {other:?}"),
        }
    }

    #[test]
    fn lists_expand_over_the_product_first_field_outermost() {
        let j = jobs(
            r#"{"defaults": {"volume": "v/e.raw"}, "jobs": [{"correction": ["classic", "ctf"], "N": [1, 2, 3],
                "output": "out/{volume}_{correction}_N{N}.png"}]}"#,
        )
        .unwrap();
        assert_eq!(j.len(), 6);
        assert_eq!(j[0].outputs, vec![PathBuf::from("/m/out/e_classic_N1.png")]);
        assert_eq!(j[5].outputs, vec![PathBuf::from("/m/out/e_ctf_N3.png")]);
        assert_eq!(j[4].index, 4);
        let args: Vec<String> = j[1].args.iter().map(|a| a.to_string_lossy().into_owned()).collect();
        assert_eq!(args[1], "/m/v/e.raw");
        assert!(args.contains(&"--correction=classic".to_string()) && args.contains(&"--oversample=2".to_string()));
    }

    #[test]
    fn clip_planes_expand_only_over_lists_of_lists_of_planes() {
        let one = jobs(r#"{"jobs": [{"output": "o.png", "clip": [1, 2, 3, 0, 0, 1]}]}"#).unwrap();
        assert_eq!(one.len(), 1);
        assert!(one[0].args.contains(&"--clip=1,2,3,0,0,1".into()));
        let two = jobs(r#"{"jobs": [{"output": "o.png", "clip": [[1, 2, 3, 0, 0, 1], [0, 0, 0, 1, 0, 0]]}]}"#).unwrap();
        assert_eq!(two.len(), 1);
        assert_eq!(two[0].args.iter().filter(|a| a.to_string_lossy().starts_with("--clip=")).count(), 2);
        let sweep = jobs(
            r#"{"jobs": [{"output": "o{index}.png", "clip": [[[1, 2, 3, 0, 0, 1]], [[1, 2, 5, 0, 0, 1], [0, 0, 0, 1, 0, 0]]], "eye": [[1, 2, 3], [4, 5, 6]], "crop": [0, 9, 0, 9, 0, 9]}]}"#,
        )
        .unwrap();
        assert_eq!(sweep.len(), 4);
        assert!(sweep[3].args.contains(&"--eye=4,5,6".into()) && sweep[3].args.contains(&"--crop=0,9,0,9,0,9".into()));
        let none = jobs(r#"{"jobs": [{"output": "o.png", "clip": []}]}"#).unwrap();
        assert!(!none[0].args.iter().any(|a| a.to_string_lossy().starts_with("--clip")));
    }

    #[test]
    fn list_valued_keys_expand_only_over_lists_of_lists() {
        let j = jobs(r#"{"jobs": [{"view-dir": [[1, 0, 0], [0, 1, 0.5]], "dims": [4, 3, 2], "output": ["a{index}.png", "b{index}.npy"], "rgba": true}]}"#).unwrap();
        assert_eq!(j.len(), 2);
        let args: Vec<String> = j[1].args.iter().map(|a| a.to_string_lossy().into_owned()).collect();
        assert!(args.contains(&"--view-dir=0,1,0.5".to_string()), "{args:?}");
        assert!(args.windows(4).any(|w| w == ["--dims", "4", "3", "2"]));
        assert!(args.contains(&"--rgba".to_string()));
        assert_eq!(j[1].outputs, vec![PathBuf::from("/m/a1.png"), PathBuf::from("/m/b1.npy")]);
    }

    #[test]
    fn bad_manifests_name_the_problem() {
        assert!(err(r#"{"jobs": []}"#).contains("empty"));
        assert!(err(r#"{"jobs": [{"output": "a.png", "colour": 1}]}"#).contains("unknown field 'colour'"));
        assert!(err(r#"{"jobs": [{"output": "a.png", "N": []}]}"#).contains("empty list"));
        assert!(err(r#"{"jobs": [{"output": "{shading}.png"}]}"#).contains("{shading}"));
        assert!(err(r#"{"jobs": [{"output": "a.png", "rgba": "yes"}]}"#).contains("true or false"));
        assert!(err(r#"{"jobs": [{"output": "a.png", "N": {"x": 1}}]}"#).contains("wrong type"));
        assert!(err(r#"{"jobs": [{"N": 2}]}"#).contains("no 'output'"));
        assert!(err(r#"{"jobs": [{"output": "a.png", "json": true}]}"#).contains("whole batch"));
        assert!(err(r#"{"jobz": []}"#).contains("unknown top-level field"));
        assert!(err(r#"{"jobs": [{"output": "a{.png"}]}"#).contains("without"));
        assert!(err(r#"{"jobs": [{"command": "compare", "output": "a.png"}]}"#).contains("needs a 'volume'"));
    }

    #[test]
    fn a_jobs_choice_replaces_the_defaults_rival() {
        let j = jobs(r#"{"defaults": {"tf": "a.json", "view": "+x"}, "jobs": [{"output": "o.png", "view-dir": "1,0,0", "N": 2}]}"#)
            .unwrap();
        let args: Vec<String> = j[0].args.iter().map(|a| a.to_string_lossy().into_owned()).collect();
        assert!(!args.iter().any(|a| a.starts_with("--view=")), "{args:?}");
        assert!(args.contains(&"--tf=/m/a.json".to_string()) && args.contains(&"--view-dir=1,0,0".to_string()));
    }

    #[test]
    fn templates_take_literal_braces_and_the_volume_stem() {
        let mut f = Map::new();
        f.insert("volume".into(), Value::String("d/head.nii.gz".into()));
        assert_eq!(fill("{{x}}_{volume}.png", &f, 3).unwrap(), "{x}_head.png");
        assert_eq!(volume_stem(Path::new("a/engine_256x256x128_uint8.raw")), "engine_256x256x128_uint8");
    }
}
