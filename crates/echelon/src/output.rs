//! The run's data files (SPEC 6), written to any `io::Write`: `trajectory.csv`, `events.csv`,
//! `metrics.json`. Numbers are written in full precision (`{}` round-trips an f64 exactly).
//!
//! Every file the workspace writes for others to read goes through [`write_atomic`] (or
//! [`AtomicFile`], when it is written bit by bit): a reader sees the old file or the new one,
//! whole, never half of one.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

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

/// The header line of `vehicle.csv`, written beside `trajectory.csv` under a vehicle model or
/// with navigation error: velocity (m/s), attitude (roll, pitch, yaw, rad), rotor speeds
/// (rad/s; empty but for a quadrotor), the navigation error (believed − true position, m) and
/// the reference the vehicle tracks (m).
pub fn write_vehicle_header(w: &mut impl Write) -> io::Result<()> {
    writeln!(
        w,
        "iteration,uav,vx,vy,vz,roll,pitch,yaw,rotor0,rotor1,rotor2,rotor3,\
         nav_x,nav_y,nav_z,ref_x,ref_y,ref_z"
    )
}

/// One row of `vehicle.csv` (see [`write_vehicle_header`]): a line per member, after the
/// mission's latest step. Writes nothing under the point model with perfect navigation.
pub fn write_vehicle_row(m: &crate::mission::Mission, w: &mut impl Write) -> io::Result<()> {
    let t = m.iteration();
    let members = (0..m.latest().positions.len()).map_while(|i| m.vehicle(i));
    for (i, v) in members.enumerate() {
        let (a, e, r) = (v.attitude, v.nav_error, v.reference);
        write!(
            w,
            "{t},{i},{},{},{},{},{},{},",
            v.velocity.x, v.velocity.y, v.velocity.z, a.x, a.y, a.z
        )?;
        match v.rotors {
            Some([r0, r1, r2, r3]) => write!(w, "{r0},{r1},{r2},{r3},")?,
            None => write!(w, ",,,,")?,
        }
        writeln!(w, "{},{},{},{},{},{}", e.x, e.y, e.z, r.x, r.y, r.z)?;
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
            csv_field(&e.detail.to_string())
        )?;
    }
    Ok(())
}

/// `formation.csv`, a swarm of more than 64 members' figures at scale, row by row (see
/// [`crate::metrics::scale`]): `iteration,phase,members,phi_p50_pct,phi_p95_pct,phi_max_pct,
/// in_formation,away_members,away_phi_p95_pct,away_in_formation` (a figure over no member is
/// left empty). Nothing to write for a smaller swarm ([`Run::scale_rows`] is empty).
pub fn write_scale(run: &Run, w: &mut impl Write) -> io::Result<()> {
    writeln!(
        w,
        "iteration,phase,members,phi_p50_pct,phi_p95_pct,phi_max_pct,in_formation,\
         away_members,away_phi_p95_pct,away_in_formation"
    )?;
    let f = |v: f64| {
        if v.is_nan() {
            String::new()
        } else {
            v.to_string()
        }
    };
    for r in &run.scale_rows {
        let phase = if r.flight { "flight" } else { "gathering" };
        writeln!(
            w,
            "{},{phase},{},{},{},{},{},{},{},{}",
            r.iteration,
            r.members,
            f(r.phi_p50_pct),
            f(r.phi_p95_pct),
            f(r.phi_max_pct),
            f(r.in_formation),
            r.away_members,
            f(r.away_phi_p95_pct),
            f(r.away_in_formation)
        )?;
    }
    Ok(())
}

/// The figures `echelon plot` draws into a run's directory, by name (each a `.png` and an
/// `.svg`).
pub const FIGURES: &[&str] = &[
    "trajectories-3d",
    "trajectories-top",
    "formation-error",
    "altitude",
    "coverage",
    "formation-scale",
];

/// A finished run's files into `dir` (created if need be), each atomically: `trajectory.csv`
/// (unless it was streamed), `events.csv`, `formation.csv` for a large swarm, `metrics.json`
/// and `scenario.toml`. A directory is one run's: what an earlier run flown into it left and
/// this one does not write (its `formation.csv`, figures, replay page) is removed, since it
/// describes that run (and a stale `formation.csv` stopped `plot`).
pub fn write_run_files(run: &Run, dir: &Path, with_trajectory: bool) -> io::Result<()> {
    fs::create_dir_all(dir)?;
    if with_trajectory {
        write_atomic(&dir.join("trajectory.csv"), |w| write_trajectory(run, w))?;
    }
    write_atomic(&dir.join("events.csv"), |w| write_events(run, w))?;
    if run.scale_rows.is_empty() {
        remove_stale(dir, "formation.csv")?;
    } else {
        write_atomic(&dir.join("formation.csv"), |w| write_scale(run, w))?;
    }
    for name in FIGURES {
        remove_stale(dir, &format!("{name}.png"))?;
        remove_stale(dir, &format!("{name}.svg"))?;
    }
    remove_stale(dir, "replay.html")?;
    write_atomic(&dir.join("metrics.json"), |w| write_metrics(run, w))?;
    write_atomic(&dir.join("scenario.toml"), |w| {
        w.write_all(run.scenario.source.as_bytes())
    })
}

/// Removes `dir/name`, an earlier run's file, if it is there.
pub fn remove_stale(dir: &Path, name: &str) -> io::Result<()> {
    match fs::remove_file(dir.join(name)) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(io::Error::new(
            e.kind(),
            format!(
                "removing the earlier run's {}: {e}",
                dir.join(name).display()
            ),
        )),
        _ => Ok(()),
    }
}

/// `metrics.json`, pretty-printed, keys in SPEC 6 order.
pub fn write_metrics(run: &Run, w: &mut impl Write) -> io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, &run.metrics)?;
    writeln!(w)
}

/// Writes a file whole or not at all: `write` fills a temporary file beside `path`, which is
/// then flushed, synced and renamed over `path`. If anything fails, `path` is left as it was and
/// the temporary is removed. Errors name `path`.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut AtomicFile) -> io::Result<()>,
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    write(&mut file).map_err(|e| file.error("writing", e))?;
    file.persist()
}

/// A file being written in place of another: the bytes go to a uniquely named temporary in the
/// target's directory (so that the final rename stays on one file system and is atomic), and
/// only [`AtomicFile::persist`] puts it at the target. Dropped without `persist` (an error, a
/// panic), it removes the temporary and the target is untouched.
///
/// Writes are buffered; their errors name the target.
pub struct AtomicFile {
    target: PathBuf,
    temporary: PathBuf,
    /// `None` once `persist` has taken it.
    writer: Option<BufWriter<File>>,
    persisted: bool,
}

/// Large enough that a streamed trajectory costs few system calls; the memory is only touched
/// as far as a file needs it.
const BUFFER: usize = 1 << 20;

impl AtomicFile {
    /// Starts a file that will replace `target`, readable by everyone (as `File::create` makes
    /// it, within the umask). The target's directory must exist.
    pub fn create(target: &Path) -> io::Result<AtomicFile> {
        AtomicFile::open(target, false)
    }

    /// As [`AtomicFile::create`], for a secret: on Unix the file is readable by its owner only,
    /// from the moment it exists.
    pub fn create_private(target: &Path) -> io::Result<AtomicFile> {
        AtomicFile::open(target, true)
    }

    fn open(target: &Path, private: bool) -> io::Result<AtomicFile> {
        let Some(name) = target.file_name() else {
            return Err(named(
                io::ErrorKind::InvalidInput,
                format!("{}: not a file name", target.display()),
            ));
        };
        let dir = target
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        // The process id and a counter make the name unique among writers; `create_new` makes
        // sure, and a name left by a killed process is skipped.
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let mut tries = 0;
        loop {
            let n = NEXT.fetch_add(1, Ordering::Relaxed);
            let mut temporary_name = std::ffi::OsString::from(".");
            temporary_name.push(name);
            temporary_name.push(format!(".{}-{n}.tmp", std::process::id()));
            let temporary = dir.join(temporary_name);
            let mut options = OpenOptions::new();
            options.write(true).create_new(true);
            #[cfg(unix)]
            if private {
                std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
            }
            #[cfg(not(unix))]
            let _ = private;
            match options.open(&temporary) {
                Ok(file) => {
                    return Ok(AtomicFile {
                        target: target.to_path_buf(),
                        temporary,
                        writer: Some(BufWriter::with_capacity(BUFFER, file)),
                        persisted: false,
                    });
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && tries < 100 => tries += 1,
                Err(e) => {
                    return Err(named(
                        e.kind(),
                        format!(
                            "creating a temporary file for {} in {}: {e}",
                            target.display(),
                            dir.display()
                        ),
                    ));
                }
            }
        }
    }

    /// The file this one will replace.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes, syncs to disk and renames the temporary over the target. On an error the
    /// temporary is removed and the target is as it was.
    pub fn persist(mut self) -> io::Result<()> {
        let writer = self
            .writer
            .take()
            .expect("the writer is there until persist");
        let file = writer
            .into_inner()
            .map_err(|e| self.error("writing", e.into_error()))?;
        // Synced before the rename: after a crash the target is the old file or the whole new
        // one, never a new name over data still in flight.
        file.sync_all().map_err(|e| self.error("syncing", e))?;
        // Closed first: some systems refuse to rename a file that is open.
        drop(file);
        fs::rename(&self.temporary, &self.target)
            .map_err(|e| self.error("renaming a temporary file over", e))?;
        self.persisted = true;
        Ok(())
    }

    /// `e`, saying what was being done to which file (unless it says so already); the kind is
    /// kept.
    fn error(&self, doing: &str, e: io::Error) -> io::Error {
        if e.get_ref().is_some_and(|inner| inner.is::<Named>()) {
            return e;
        }
        named(e.kind(), format!("{doing} {}: {e}", self.target.display()))
    }

    fn writer(&mut self) -> &mut BufWriter<File> {
        self.writer
            .as_mut()
            .expect("the writer is there until persist")
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer()
            .write(buf)
            .map_err(|e| self.error("writing", e))
    }

    // Straight to the buffer's own `write_all`: the default would loop over `write`.
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.writer()
            .write_all(buf)
            .map_err(|e| self.error("writing", e))
    }

    fn flush(&mut self) -> io::Result<()> {
        self.writer().flush().map_err(|e| self.error("writing", e))
    }
}

/// The message of an error that already names its file, so that it is not named twice on its
/// way out through [`write_atomic`].
#[derive(Debug)]
struct Named(String);

impl std::fmt::Display for Named {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Named {}

fn named(kind: io::ErrorKind, message: String) -> io::Error {
    io::Error::new(kind, Named(message))
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Some(writer) = self.writer.take() {
            // Closed without writing out the buffer: the file is going anyway.
            drop(writer.into_parts());
        }
        if !self.persisted {
            let _ = fs::remove_file(&self.temporary);
        }
    }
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
    use std::io::Write;
    use std::path::{Path, PathBuf};

    use super::{AtomicFile, csv_field, write_atomic};

    /// An empty directory of this test's own under the system's temporary directory.
    fn scratch(test: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("echelon-output-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// The names in a directory, sorted.
    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_file_appears_only_complete() {
        let dir = scratch("complete");
        let path = dir.join("data.csv");
        write_atomic(&path, |w| {
            w.write_all(b"first half,")?;
            w.flush()?;
            // Half written: nothing at the target yet, only a hidden temporary beside it.
            assert!(!path.exists());
            let names = entries(&dir);
            assert_eq!(names.len(), 1, "{names:?}");
            assert!(names[0].starts_with(".data.csv.") && names[0].ends_with(".tmp"));
            w.write_all(b"second half\n")
        })
        .unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "first half,second half\n"
        );
        assert_eq!(entries(&dir), ["data.csv"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_writer_that_fails_leaves_the_old_file_and_no_temporary() {
        let dir = scratch("fails");
        let path = dir.join("metrics.json");
        std::fs::write(&path, "old").unwrap();
        let e = write_atomic(&path, |w| {
            w.write_all(b"new, but not all of it")?;
            Err(std::io::Error::other("the run went wrong"))
        })
        .unwrap_err();
        let message = e.to_string();
        assert_eq!(
            message,
            format!("writing {}: the run went wrong", path.display())
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(entries(&dir), ["metrics.json"]);
        // A panic on the way is the same: the temporary goes as the file is dropped.
        let panicked = std::panic::catch_unwind(|| {
            let _ = write_atomic(&path, |w| {
                w.write_all(b"new")?;
                panic!("in the middle of a write")
            });
        });
        assert!(panicked.is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(entries(&dir), ["metrics.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn writing_over_an_existing_file_replaces_it() {
        let dir = scratch("replaces");
        let path = dir.join("events.csv");
        std::fs::write(&path, "a much longer old file than the new one\n").unwrap();
        write_atomic(&path, |w| w.write_all(b"new\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new\n");
        assert_eq!(entries(&dir), ["events.csv"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_streamed_file_is_there_only_once_persisted() {
        let dir = scratch("streamed");
        let path = dir.join("trajectory.csv");
        std::fs::write(&path, "previous run").unwrap();
        let mut file = AtomicFile::create(&path).unwrap();
        assert_eq!(file.target(), path);
        for row in 0..1000 {
            writeln!(file, "{row}").unwrap();
        }
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "previous run");
        file.persist().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 1000);
        assert_eq!(text.lines().last(), Some("999"));
        // Dropped without persisting (a run that failed): the previous file stays.
        let mut file = AtomicFile::create(&path).unwrap();
        writeln!(file, "half a run").unwrap();
        drop(file);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
        assert_eq!(entries(&dir), ["trajectory.csv"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn errors_name_the_file() {
        let dir = scratch("errors");
        let path = dir.join("no-such-directory").join("metrics.json");
        let e = write_atomic(&path, |_| Ok(())).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_private_file_is_its_owners_alone_from_the_start() {
        use std::os::unix::fs::PermissionsExt;
        let dir = scratch("private");
        let path = dir.join("0.secret");
        let mut file = AtomicFile::create_private(&path).unwrap();
        let temporary = dir.join(&entries(&dir)[0]);
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&temporary), 0o600);
        file.write_all(b"key").unwrap();
        file.persist().unwrap();
        assert_eq!(mode(&path), 0o600);
        std::fs::remove_dir_all(&dir).unwrap();
    }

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
