//! One process of a networked echelon swarm (started by `echelon swarm`):
//!
//! ```text
//! echelon-agent member <run-dir> <uav>   # flies one member
//! echelon-agent observe <run-dir>        # records the run
//! ```

use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["member", dir, uav] => match uav.parse() {
            Ok(uav) => echelon_net::agent::member(Path::new(dir), uav),
            Err(_) => Err(anyhow::anyhow!("uav: not a number: {uav}")),
        },
        ["observe", dir] => echelon_net::agent::observer(Path::new(dir)),
        _ => Err(anyhow::anyhow!(
            "usage: echelon-agent member <run-dir> <uav> | echelon-agent observe <run-dir>"
        )),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("echelon-agent: {e:#}");
            ExitCode::FAILURE
        }
    }
}
