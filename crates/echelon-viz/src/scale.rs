//! `formation.csv` read back: a large swarm's figures at scale, row by row (see
//! `echelon::metrics::scale`).

use std::path::Path;

use crate::rundata::ReadError;

/// One row of `formation.csv`; a figure over no member is NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleLine {
    pub members: usize,
    pub phi_p50_pct: f64,
    pub phi_p95_pct: f64,
    pub phi_max_pct: f64,
    pub in_formation: f64,
    pub away_phi_p95_pct: f64,
    pub away_in_formation: f64,
}

/// The file's rows, one per row of `trajectory.csv` (`rows` of them); `None` without the file
/// (a swarm of 64 or fewer).
pub fn read_scale(path: &Path, rows: usize) -> Result<Option<Vec<ScaleLine>>, ReadError> {
    if !path.exists() {
        return Ok(None);
    }
    let bad = |reason: String| ReadError::Format {
        path: path.to_path_buf(),
        reason,
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let mut out = Vec::with_capacity(rows);
    for (line, record) in reader.records().enumerate() {
        let record = record.map_err(|e| bad(e.to_string()))?;
        let field = |k: usize| -> Result<f64, ReadError> {
            match record.get(k) {
                Some("") => Ok(f64::NAN),
                Some(v) => v
                    .parse()
                    .map_err(|_| bad(format!("row {}: bad column {}", line + 2, k + 1))),
                None => Err(bad(format!("row {}: too few columns", line + 2))),
            }
        };
        if field(0)? as usize != line {
            return Err(bad(format!("row {}: not iteration {line}", line + 2)));
        }
        out.push(ScaleLine {
            members: field(2)? as usize,
            phi_p50_pct: field(3)?,
            phi_p95_pct: field(4)?,
            phi_max_pct: field(5)?,
            in_formation: field(6)?,
            away_phi_p95_pct: field(8)?,
            away_in_formation: field(9)?,
        });
    }
    if out.len() != rows {
        return Err(bad(format!(
            "{} rows for trajectory.csv's {rows} iterations",
            out.len()
        )));
    }
    Ok(Some(out))
}
