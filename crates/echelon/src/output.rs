//! The run's data files (SPEC 6), written to any `io::Write`: `trajectory.csv`, `events.csv`,
//! `metrics.json`. Numbers are written in full precision (`{}` round-trips an f64 exactly).
//! Making the files atomic is the caller's business (the CLI writes a temporary, then renames).

use std::io::{self, Write};

use crate::mission::Run;
use crate::record::Row;

/// `iteration,phase,uav,x,y,z,status`: every member every row, then the virtual leader (`vl`).
pub fn write_trajectory(run: &Run, w: &mut impl Write) -> io::Result<()> {
    write_trajectory_header(w)?;
    for f in &run.frames {
        write_frame(&f.row(), w)?;
    }
    Ok(())
}

/// The header line of `trajectory.csv`.
pub fn write_trajectory_header(w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "iteration,phase,uav,x,y,z,status")
}

/// One row of `trajectory.csv`: a line per member, then the virtual leader's. A streaming
/// writer calls this after each step, so a run never holds its whole trajectory.
pub fn write_frame(f: &Row, w: &mut impl Write) -> io::Result<()> {
    let phase = f.phase.as_str();
    for (i, (p, s)) in f.positions.iter().zip(f.status).enumerate() {
        writeln!(
            w,
            "{},{phase},{i},{},{},{},{}",
            f.iteration,
            p.x,
            p.y,
            p.z,
            s.as_str()
        )?;
    }
    if let Some(p) = f.virtual_leader {
        writeln!(
            w,
            "{},{phase},vl,{},{},{},active",
            f.iteration, p.x, p.y, p.z
        )?;
    }
    Ok(())
}

/// `iteration,kind,uav,detail`; the detail is quoted when it needs to be (RFC 4180).
pub fn write_events(run: &Run, w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "iteration,kind,uav,detail")?;
    for e in &run.events {
        let uav = e.uav.map(|u| u.to_string()).unwrap_or_default();
        writeln!(
            w,
            "{},{},{uav},{}",
            e.iteration,
            e.kind,
            csv_field(&e.detail)
        )?;
    }
    Ok(())
}

/// `metrics.json`, pretty-printed, keys in SPEC 6 order.
pub fn write_metrics(run: &Run, w: &mut impl Write) -> io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, &run.metrics)?;
    writeln!(w)
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::csv_field;

    #[test]
    fn fields_are_quoted_only_when_needed() {
        assert_eq!(
            csv_field("shape=triangle; slots=0:1:2"),
            "shape=triangle; slots=0:1:2"
        );
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\", ok"), "\"say \"\"hi\"\", ok\"");
    }
}
