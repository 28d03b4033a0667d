//! `ocray view VOLUME...`: serves the volumes to a browser (docs/viewer.md)
//! until SIGINT (exit 130) or SIGTERM (exit 143).

use super::args::{OnOff, RenderOpts, VolumeArgs};
use super::{CliError, CliResult};
use clap::Args;
use ocray::view::frames::Served;
use ocray::view::{ViewConfig, ViewError, Viewer};
use serde_json::{json, Map, Value};
use std::net::IpAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

/// Arguments of `ocray view`.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Volume files (as `render` reads them); none serves the built-in Figure 1 phantom.
    pub volumes: Vec<PathBuf>,
    #[command(flatten)]
    pub vol: VolumeArgs,
    /// The page's starting view (and the server's --backend, --threads and Vulkan options).
    #[command(flatten)]
    pub opts: RenderOpts,
    /// The port (0 or none: a free one).
    #[arg(long, value_name = "P", default_value = "0")]
    pub port: u16,
    /// The address to listen on (default the loopback 127.0.0.1; any other is reachable from the network).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1")]
    pub host: String,
    /// The token every request needs (default $OCRAY_TOKEN, else a random one).
    #[arg(long, value_name = "T")]
    pub token: Option<String>,
    /// The path the server is reached under behind a proxy (the printed URL's; default /).
    #[arg(long, value_name = "PATH", default_value = "/")]
    pub base_url: String,
    /// An origin (scheme://host[:port]) besides the server's own whose pages may use it, and whose
    /// host passes the Host check: a proxy in front of it (repeatable).
    #[arg(long, value_name = "ORIGIN")]
    pub allow_origin: Vec<String>,
}

/// Most bytes of a `--tf` file the starting view inlines (a request body's cap).
const MAX_TF: u64 = ocray::view::request::MAX_BODY as u64;

/// The render options as request keys: the page's starting view.
fn start_keys(o: &RenderOpts) -> CliResult<Map<String, Value>> {
    let mut m = Map::new();
    let mut put = |k: &str, v: Value| {
        m.insert(k.to_string(), v);
    };
    if let Some(p) = &o.tf {
        let text = ocray::input::read_text(p, MAX_TF).map_err(|e| CliError::input(format!("{}: {e}", p.display())))?;
        let v: Value = serde_json::from_str(&text)
            .map_err(|e| CliError::input(format!("{}: not valid JSON: {e}", p.display())))?;
        put("tf", v);
    }
    let text = |v: &Option<String>| v.as_ref().map(|s| json!(s));
    let num = |v: Option<f64>| v.map(|x| json!(x));
    let onoff = |v: OnOff| json!(if v == OnOff::On { "on" } else { "off" });
    let fields: [(&str, Option<Value>); 28] = [
        ("tf-preset", text(&o.tf_preset)),
        ("tf-name", text(&o.tf_name)),
        ("tf-rescale", o.tf_rescale.map(onoff)),
        ("window", num(o.window)),
        ("level", num(o.level)),
        ("N", o.oversample.map(|n| json!(n))),
        ("correction", text(&o.correction)),
        // The defaults (on, black) are left out: a request's are the same.
        ("shading", (o.shading == OnOff::Off).then(|| onoff(o.shading))),
        ("ert", (o.ert == OnOff::Off).then(|| onoff(o.ert))),
        ("skipping", (o.skipping == OnOff::Off).then(|| onoff(o.skipping))),
        ("view", text(&o.view)),
        ("view-dir", text(&o.view_dir)),
        ("azimuth", num(o.azimuth)),
        ("elevation", num(o.elevation)),
        ("up", text(&o.up)),
        ("size", text(&o.size)),
        ("pixel-spacing", num(o.pixel_spacing)),
        ("opacity-unit-distance", num(o.opacity_unit_distance)),
        ("projection", text(&o.projection)),
        ("fov", num(o.fov)),
        ("eye", text(&o.eye)),
        ("look-at", text(&o.look_at)),
        ("crop", text(&o.crop)),
        ("crop-ras", text(&o.crop_ras)),
        ("slab", num(o.slab)),
        ("blend", text(&o.blend)),
        ("background", (o.background.trim() != "0,0,0").then(|| json!(o.background))),
        ("lo", num(o.lo)),
    ];
    for (k, v) in fields {
        if let Some(v) = v {
            put(k, v);
        }
    }
    if let Some(hi) = o.hi {
        put("hi", json!(hi));
    }
    if !o.clip.is_empty() {
        put("clip", json!(o.clip));
    }
    Ok(m)
}

/// The volumes, loaded once each (none: the phantom).
fn load(a: &ViewArgs) -> CliResult<Vec<Served>> {
    if a.volumes.is_empty() {
        return Ok(vec![Served {
            id: "0".into(),
            name: "built-in Figure 1 phantom (256^3)".into(),
            path: String::new(),
            volume: Arc::new(super::args::default_scene()),
            default_n: 5,
            default_tf: "phantom",
        }]);
    }
    a.volumes
        .iter()
        .enumerate()
        .map(|(i, p)| {
            Ok(Served {
                id: i.to_string(),
                name: p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned()),
                // Absolute: "Copy command" and a manifest job work from anywhere.
                path: std::fs::canonicalize(p).unwrap_or_else(|_| p.clone()).display().to_string(),
                volume: Arc::new(a.vol.load(p)?),
                default_n: 1,
                default_tf: "auto",
            })
        })
        .collect()
}

/// Runs `ocray view`.
pub fn run(a: ViewArgs) -> CliResult<ExitCode> {
    let host: IpAddr = a.host.trim_start_matches('[').trim_end_matches(']').parse().map_err(|_| {
        CliError::input(format!("--host '{}': not an IP address (e.g. 127.0.0.1, ::1, 0.0.0.0)", a.host))
    })?;
    let token = match a.token.clone().or_else(|| std::env::var("OCRAY_TOKEN").ok().filter(|t| !t.is_empty())) {
        Some(t) if t.chars().all(|c| c.is_ascii_graphic() && !"&#%+?".contains(c)) => t,
        Some(_) => return Err(CliError::input("the token must be printable ASCII without spaces or & # % + ?")),
        None => ocray::view::random_token().map_err(|e| CliError::Internal(format!("no random token: {e}")))?,
    };
    let start = start_keys(&a.opts)?;
    // Refused before anything loads: the starting view's own options.
    let req = ocray::view::request::decode_map(&start).map_err(CliError::input)?;
    let params = req.render.params(1, ocray::correction::Correction::Ctf).map_err(CliError::input)?;
    let mut backend = a.opts.backend()?;
    backend.warm_up(&params)?;
    let volumes = load(&a)?;
    // Before the line is printed: a signal from then on ends the server.
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .map_err(|e| CliError::Internal(format!("cannot handle signals: {e}")))?;
    for o in &a.allow_origin {
        if !(o.starts_with("http://") || o.starts_with("https://")) || o.trim_end_matches('/').matches('/').count() != 2
        {
            return Err(CliError::input(format!(
                "--allow-origin '{o}': expected scheme://host[:port], e.g. https://hub.example.org"
            )));
        }
    }
    let config = ViewConfig {
        host,
        port: a.port,
        token,
        base_url: a.base_url.clone(),
        start,
        threads: a.opts.threads,
        allow_origins: a.allow_origin.clone(),
    };
    let viewer = Viewer::start(config, volumes, backend).map_err(|e| match e {
        ViewError::Runtime(_) => CliError::Internal(e.to_string()),
        other => CliError::input(other.to_string()),
    })?;
    if !ocray::view::is_loopback(host) {
        complain!(
            "warning",
            "listening on {}, which is not a loopback address: anyone who can reach it and has the token can use it; the token is the only protection",
            viewer.addr()
        );
    }
    say!("ocray view: {}", viewer.url());
    {
        use std::io::Write as _;
        let _ = std::io::stdout().flush();
    }
    let sig = signals.forever().next().unwrap_or(SIGTERM);
    viewer.stop();
    Ok(ExitCode::from((128 + sig) as u8))
}

#[cfg(test)]
mod tests {
    use super::super::render_args::RenderArgs;
    use clap::{CommandFactory, Parser};
    use ocray::view::request::{Kind, LOAD_KEYS, RENDER_KEYS, SERVER_KEYS};

    #[derive(Parser)]
    struct Render {
        #[command(flatten)]
        args: RenderArgs,
    }

    /// Every option of `ocray render` is a request key (taking its values
    /// as the option does), a server's or a load option, or `output`; and
    /// every request key is an option of `ocray render`.
    #[test]
    fn the_request_keys_are_render_s_options() {
        let cmd = Render::command();
        for arg in cmd.get_arguments() {
            let Some(long) = arg.get_long() else { continue };
            if let Some((_, kind)) = RENDER_KEYS.iter().find(|(k, _)| *k == long) {
                let flag = !arg.get_action().takes_values();
                let repeated = matches!(arg.get_action(), clap::ArgAction::Append);
                assert_eq!(flag, *kind == Kind::Flag, "--{long}");
                assert_eq!(repeated, *kind == Kind::Planes, "--{long}");
            } else {
                assert!(SERVER_KEYS.contains(&long) || LOAD_KEYS.contains(&long) || long == "output", "--{long}");
            }
        }
        for (k, _) in RENDER_KEYS {
            assert!(cmd.get_arguments().any(|a| a.get_long() == Some(k)), "{k} is not an option of ocray render");
        }
        for k in SERVER_KEYS.iter().chain(LOAD_KEYS.iter()) {
            assert!(cmd.get_arguments().any(|a| a.get_long() == Some(k)), "{k} is not an option of ocray render");
        }
    }
}
