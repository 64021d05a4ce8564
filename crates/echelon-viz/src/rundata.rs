//! A finished run, read back from its directory (SPEC 6 files plus `scenario.toml`): nothing is
//! simulated again.

use std::path::{Path, PathBuf};

use echelon::flocking::recorded_phi;
use echelon::metrics::{isolated_phi, phi};
use echelon::record::{Detail, Reformation, Scope};
pub use echelon::record::{Event, EventKind};
use echelon::topology::linked;
pub use echelon::world::Status;
use echelon::{Algorithm, Scenario};
use glam::{DVec2, DVec3};

/// Why a run directory could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    // Not `source`: thiserror would chain it, and the reason was printed twice.
    #[error("{}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error(transparent)]
    Scenario(#[from] echelon::ScenarioError),
}

/// A formation in force from `from` on: member → slot offset from the anchor.
#[derive(Clone, Debug, PartialEq)]
pub struct Slots {
    pub from: u64,
    pub shape: String,
    pub slots: Vec<(usize, DVec2)>,
}

/// Everything the figures and the replay need.
#[derive(Clone, Debug)]
pub struct RunData {
    pub dir: PathBuf,
    pub scenario: Scenario,
    pub metrics: serde_json::Value,
    pub count: usize,
    /// Each row's iteration: 0, 1, 2, … or, for a run recorded with `--record-every K`, 0, K,
    /// 2K, … and the last.
    pub iterations: Vec<u64>,
    /// Per row: phase is flight?
    pub flight: Vec<bool>,
    /// `positions[t][i]`.
    pub positions: Vec<Vec<DVec3>>,
    pub status: Vec<Vec<Status>>,
    pub virtual_leader: Vec<Option<DVec3>>,
    pub events: Vec<Event>,
    pub formations: Vec<Slots>,
    /// `attitude[t][i]`: roll, pitch, yaw (rad), from `vehicle.csv` when the run flew
    /// quadrotors.
    pub attitude: Option<Vec<Vec<DVec3>>>,
    /// A swarm of more than 64: `formation.csv`, its figures at scale by row.
    pub scale: Option<Vec<crate::scale::ScaleLine>>,
}

fn format_error(path: &Path, reason: impl Into<String>) -> ReadError {
    ReadError::Format {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn read(path: &Path) -> Result<String, ReadError> {
    std::fs::read_to_string(path).map_err(|error| ReadError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// `vehicle.csv`'s roll, pitch and yaw by row and member, if the file is there and has rotor
/// speeds (a quadrotor's); the rows must be those of `trajectory.csv`.
fn read_attitude(
    path: &Path,
    iterations: &[u64],
    count: usize,
) -> Result<Option<Vec<Vec<DVec3>>>, ReadError> {
    if !path.exists() {
        return Ok(None);
    }
    let rows = iterations.len();
    let mut reader = csv::Reader::from_path(path).map_err(|e| format_error(path, e.to_string()))?;
    let mut attitude = vec![vec![DVec3::ZERO; count]; rows];
    let mut seen = 0;
    for (line, record) in reader.records().enumerate() {
        let record = record.map_err(|e| format_error(path, e.to_string()))?;
        let bad = |what: &str| format_error(path, format!("row {}: bad {what}", line + 2));
        if record.len() < 9 || record[8].is_empty() {
            return Ok(None);
        }
        let iteration: u64 = record[0].parse().map_err(|_| bad("iteration"))?;
        let i: usize = record[1].parse().map_err(|_| bad("uav"))?;
        let angle = |k: usize| record[k].parse::<f64>().map_err(|_| bad("attitude"));
        let slot = iterations
            .binary_search(&iteration)
            .ok()
            .and_then(|t| attitude.get_mut(t))
            .and_then(|row| row.get_mut(i))
            .ok_or_else(|| bad("row: not one of trajectory.csv's"))?;
        *slot = DVec3::new(angle(5)?, angle(6)?, angle(7)?);
        seen += 1;
    }
    if seen != rows * count {
        return Err(format_error(
            path,
            "needs a row for every member and iteration of trajectory.csv",
        ));
    }
    Ok(Some(attitude))
}

impl RunData {
    pub fn load(dir: &Path) -> Result<RunData, ReadError> {
        let scenario_path = dir.join("scenario.toml");
        let mut scenario =
            Scenario::from_toml_str(&read(&scenario_path)?, &scenario_path.display().to_string())?;
        let metrics_path = dir.join("metrics.json");
        let metrics: serde_json::Value = serde_json::from_str(&read(&metrics_path)?)
            .map_err(|e| format_error(&metrics_path, e.to_string()))?;
        // The run may have overridden the file's algorithm; the figures follow the run.
        if let Some(a) = metrics["algorithm"].as_str().and_then(|a| a.parse().ok()) {
            scenario.algorithm = a;
        }

        let trajectory_path = dir.join("trajectory.csv");
        let mut reader = csv::Reader::from_path(&trajectory_path)
            .map_err(|e| format_error(&trajectory_path, e.to_string()))?;
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| format_error(&trajectory_path, e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        if header != ["iteration", "phase", "uav", "x", "y", "z", "status"] {
            return Err(format_error(
                &trajectory_path,
                format!("unexpected columns {header:?}"),
            ));
        }
        let mut data = RunData {
            dir: dir.to_path_buf(),
            count: 0,
            iterations: Vec::new(),
            flight: Vec::new(),
            positions: Vec::new(),
            status: Vec::new(),
            virtual_leader: Vec::new(),
            events: Vec::new(),
            formations: Vec::new(),
            attitude: None,
            scale: None,
            scenario,
            metrics,
        };
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| format_error(&trajectory_path, e.to_string()))?;
            let bad = |what: &str| {
                format_error(&trajectory_path, format!("row {}: bad {what}", line + 2))
            };
            let iteration: u64 = record[0].parse().map_err(|_| bad("iteration"))?;
            let xyz = (1..4)
                .map(|k| record[2 + k].parse::<f64>().map_err(|_| bad("coordinate")))
                .collect::<Result<Vec<_>, _>>()?;
            let p = DVec3::new(xyz[0], xyz[1], xyz[2]);
            // A new row at a later iteration (every one, or every K-th: `--record-every`).
            match data.iterations.last() {
                Some(&last) if last == iteration => {}
                last if last.is_none_or(|&l| iteration > l) => {
                    data.iterations.push(iteration);
                    data.positions.push(Vec::new());
                    data.status.push(Vec::new());
                    data.virtual_leader.push(None);
                    data.flight.push(&record[1] == "flight");
                }
                _ => return Err(bad("iteration order")),
            }
            let t = data.positions.len() - 1;
            if &record[2] == "vl" {
                data.virtual_leader[t] = Some(p);
                continue;
            }
            let status: Status = record[6].parse().map_err(|_| bad("status"))?;
            data.positions[t].push(p);
            data.status[t].push(status);
        }
        data.count = data.positions.first().map_or(0, Vec::len);
        if data.count == 0 || data.positions.iter().any(|row| row.len() != data.count) {
            return Err(format_error(
                &trajectory_path,
                "every iteration needs a row for every member",
            ));
        }

        let events_path = dir.join("events.csv");
        let mut reader = csv::Reader::from_path(&events_path)
            .map_err(|e| format_error(&events_path, e.to_string()))?;
        for record in reader.records() {
            let record = record.map_err(|e| format_error(&events_path, e.to_string()))?;
            let kind = record[1]
                .parse()
                .map_err(|e: String| format_error(&events_path, e))?;
            let event = Event {
                iteration: record[0]
                    .parse()
                    .map_err(|_| format_error(&events_path, "bad iteration"))?,
                kind,
                uav: record[2].parse().ok(),
                detail: Detail::parse(kind, &record[3])
                    .map_err(|e: String| format_error(&events_path, e))?,
            };
            // A yielding ring's slides (`yield` events, large swarms only) are not kept: a large
            // swarm's E comes from formation.csv, and tens of thousands of slot lists would not
            // fit.
            if let (EventKind::Reformation, Some(reformation)) = (event.kind, event.detail.slots())
            {
                let slots = Slots::after(event.iteration, reformation, data.formations.last())
                    .ok_or_else(|| format_error(&events_path, "a repair before any formation"))?;
                data.formations.push(slots);
            }
            data.events.push(event);
        }
        if data.formations.is_empty() {
            return Err(format_error(
                &events_path,
                "no reformation event: the slots are unknown",
            ));
        }
        if data.iterations.first() != Some(&0) {
            return Err(format_error(&trajectory_path, "no row for iteration 0"));
        }
        data.attitude = read_attitude(&dir.join("vehicle.csv"), &data.iterations, data.count)?;
        let every = data.last_iteration_recorded() as usize + 1;
        data.scale = crate::scale::read_scale(&dir.join("formation.csv"), every)?;
        Ok(data)
    }

    pub fn rows(&self) -> usize {
        self.positions.len()
    }

    /// The formation in force at row t.
    pub fn formation_at(&self, t: usize) -> &Slots {
        let iteration = self.iterations[t];
        self.formations
            .iter()
            .rev()
            .find(|f| f.from <= iteration)
            .unwrap_or(&self.formations[0])
    }

    /// The last row at or before `iteration` (row 0 before the first).
    pub fn row_at(&self, iteration: u64) -> usize {
        self.iterations
            .partition_point(|&i| i <= iteration)
            .saturating_sub(1)
    }

    /// The last iteration in `trajectory.csv`.
    pub fn last_iteration_recorded(&self) -> u64 {
        self.iterations.last().copied().unwrap_or(0)
    }

    /// Anchor position at row t: the virtual leader, or the LT leader (the slot at offset 0).
    pub fn anchor_at(&self, t: usize) -> Option<DVec3> {
        self.virtual_leader[t].or_else(|| {
            let f = self.formation_at(t);
            f.slots
                .iter()
                .find(|(_, o)| *o == DVec2::ZERO)
                .map(|(m, _)| self.positions[t][*m])
        })
    }

    /// Swarm formation error E at row t, percent (SPEC 4.4), from the rows and the slots; for
    /// the flocking baseline, its lattice deviation ([`echelon::flocking::lattice_phi`]); for a
    /// swarm of more than 64, from `formation.csv` (its sparse links are not rebuilt here).
    pub fn formation_error_pct(&self, t: usize) -> f64 {
        // A large swarm's E, its worst member's φ over its sparse links, as the run measured it.
        if let Some(scale) = &self.scale {
            return scale[self.iterations[t] as usize].phi_max_pct;
        }
        let f = self.formation_at(t);
        if self.scenario.algorithm == Algorithm::Flocking {
            let lattice = self.scenario.lattice();
            let (x, status) = (&self.positions[t], &self.status[t]);
            let members: Vec<usize> = f.slots.iter().map(|(m, _)| *m).collect();
            let active = members.iter().filter(|&&m| status[m] == Status::Active);
            let isolated = isolated_phi(active.clone().count(), self.scenario.params.epsilon_r);
            let worst = active
                .map(|&i| recorded_phi(i, x, status, &members, &lattice).unwrap_or(isolated))
                .fold(0.0, f64::max);
            return 100.0 * worst / self.scenario.params.epsilon_r;
        }
        let vl = self.virtual_leader[t];
        let range = self.scenario.params.comm_range;
        let active: Vec<(usize, DVec2)> = f
            .slots
            .iter()
            .copied()
            .filter(|(m, _)| self.status[t][*m] == Status::Active)
            .collect();
        let worst = active
            .iter()
            .map(|&(i, oi)| {
                let x = self.positions[t][i];
                let others = active
                    .iter()
                    .filter(|(j, _)| *j != i && linked((x - self.positions[t][*j]).length(), range))
                    .map(|&(j, oj)| (self.positions[t][j], (oi - oj).length()));
                phi(x, vl.map(|a| (a, oi.length())), others)
                    .unwrap_or(isolated_phi(active.len(), self.scenario.params.epsilon_r))
            })
            .fold(0.0, f64::max);
        100.0 * worst / self.scenario.params.epsilon_r
    }

    /// LT: the leader UAV (the member at slot offset zero); `None` in VLT.
    pub fn lt_leader(&self) -> Option<usize> {
        if self.virtual_leader.first().copied().flatten().is_some() {
            return None;
        }
        self.formations[0]
            .slots
            .iter()
            .find(|(_, o)| *o == DVec2::ZERO)
            .map(|(m, _)| *m)
    }

    /// The first flight row, if the mission got that far.
    pub fn flight_start(&self) -> Option<usize> {
        self.flight.iter().position(|f| *f)
    }

    pub fn algorithm(&self) -> &str {
        self.metrics["algorithm"].as_str().unwrap_or("?")
    }

    pub fn success(&self) -> bool {
        self.metrics["success"].as_bool().unwrap_or(false)
    }

    /// The last iteration run.
    pub fn last_iteration(&self) -> u64 {
        let phase = |p: &str| {
            self.metrics["phases"][p]["iterations"]
                .as_u64()
                .unwrap_or(0)
        };
        phase("gathering") + phase("flight")
    }

    /// The task flown last and its target: the file's, or the last one an order of the timed
    /// plan gave before the end.
    pub fn task(&self) -> (&echelon::task::Task, DVec3) {
        self.scenario.task_at(self.last_iteration())
    }

    /// The iteration of the order that gave the last task (0 for the file's).
    pub fn task_given_at(&self) -> u64 {
        self.scenario
            .task_given_at(self.last_iteration())
            .unwrap_or(0)
    }

    /// The last task's waypoints as flown: as given, re-listed from k on by each
    /// `waypoints from k: x:y:z …` event since (a scan's lanes and repairs).
    pub fn task_waypoints(&self) -> Vec<DVec3> {
        let mut points = self.task().0.waypoints.clone();
        let since = self.task_given_at();
        let events = self.events.iter().filter(|e| e.iteration >= since);
        for e in events.filter(|e| e.kind == EventKind::Waypoint) {
            let Detail::Text(detail) = &e.detail else {
                continue;
            };
            let Some((from, list)) = detail
                .strip_prefix("waypoints from ")
                .and_then(|r| r.split_once(": "))
            else {
                continue;
            };
            let parsed: Option<Vec<DVec3>> = list
                .split(' ')
                .map(|p| {
                    let v: Vec<f64> = p
                        .split(':')
                        .map(|x| x.parse().ok())
                        .collect::<Option<_>>()?;
                    (v.len() == 3).then(|| DVec3::new(v[0], v[1], v[2]))
                })
                .collect();
            if let (Ok(from), Some(parsed)) = (from.parse::<usize>(), parsed) {
                points.truncate(from);
                points.extend(parsed);
            }
        }
        points
    }

    /// A scan's cells seen by the recorded rows (every row unless `--record-every` thinned
    /// them) since the scan was given: the grid, each free cell seen or not.
    pub fn coverage(&self) -> Option<echelon::task::scan::Coverage> {
        let area = self.task().0.scan.as_ref()?;
        let z = self.scenario.params.altitude;
        let since = self.task_given_at();
        let obstacles = self.obstacles_at(since);
        let fences = &self.scenario.geofences;
        let mut c = echelon::task::scan::Coverage::new(area, &obstacles, fences, z);
        let rows = self.row_at(since)..self.positions.len();
        for t in rows.filter(|&t| self.flight[t]) {
            for (p, s) in self.positions[t].iter().zip(&self.status[t]) {
                if *s == Status::Active {
                    c.observe(*p);
                }
            }
        }
        Some(c)
    }
}

impl RunData {
    /// The obstacles in force at row `row` (see [`echelon::task::plan`]).
    pub fn obstacles_at(&self, row: u64) -> Vec<echelon::world::Obstacle> {
        let world = self.scenario.obstacles_at(row);
        world.into_iter().map(|(_, o)| o).collect()
    }
}

impl Slots {
    /// The slots in force after a reformation event at `from`. A large swarm's repair lists
    /// only what changed: the `previous` formation's slots, less the lost members, with the
    /// listed slots put in. `None` for a repair with no formation before it.
    fn after(from: u64, r: &Reformation, previous: Option<&Slots>) -> Option<Slots> {
        let listed = r.slots.iter().map(|s| (s.member as usize, s.offset));
        let gone = match &r.scope {
            Scope::Whole => {
                return Some(Slots {
                    from,
                    shape: r.shape.clone(),
                    slots: listed.collect(),
                });
            }
            Scope::Subswarm { without, .. } | Scope::Kept { without } => without,
            Scope::Yield { .. } => &Vec::new(),
        };
        let mut slots: Vec<(usize, DVec2)> = previous?
            .slots
            .iter()
            .copied()
            .filter(|(m, _)| !gone.contains(m) && !r.slots.iter().any(|l| l.member as usize == *m))
            .collect();
        slots.extend(listed);
        slots.sort_by_key(|(m, _)| *m);
        Some(Slots {
            from,
            shape: r.shape.clone(),
            slots,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(from: u64, detail: &str, previous: Option<&Slots>) -> Option<Slots> {
        Slots::after(from, &detail.parse().ok()?, previous)
    }

    #[test]
    fn slots_parse_from_the_reformation_detail() {
        let s = parse(
            7,
            "shape=6-gon, leader on a vertex; slots=0:1.5:0 3:-0.75:1.299",
            None,
        )
        .unwrap();
        assert_eq!(s.shape, "6-gon, leader on a vertex");
        assert_eq!(
            s.slots,
            vec![(0, DVec2::new(1.5, 0.0)), (3, DVec2::new(-0.75, 1.299))]
        );
        assert!(parse(0, "nonsense", None).is_none());
    }

    #[test]
    fn a_large_swarms_repairs_update_the_slots_they_list() {
        let all = parse(0, "shape=grid 2x2; slots=0:0:0 1:1:0 2:0:1 3:1:1", None).unwrap();
        let kept = parse(9, "shape=grid 2x2; kept slots, without 1 3", Some(&all)).unwrap();
        assert_eq!(kept.from, 9);
        assert_eq!(kept.shape, "grid 2x2");
        assert_eq!(
            kept.slots,
            vec![(0, DVec2::ZERO), (2, DVec2::new(0.0, 1.0))]
        );
        let sub = parse(
            12,
            "shape=grid 1x2 of 2 subswarms (2-gons); subswarm 1, subswarm 0 merged into it, \
             without 0; slots=2:5:5:1 3:6:6:1",
            Some(&all),
        )
        .unwrap();
        assert_eq!(
            sub.slots,
            vec![
                (1, DVec2::new(1.0, 0.0)),
                (2, DVec2::new(5.0, 5.0)),
                (3, DVec2::new(6.0, 6.0))
            ]
        );
        assert!(parse(3, "shape=x; kept slots, without 1", None).is_none());
    }
}
