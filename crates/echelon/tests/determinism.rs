//! Same scenario, same seed: the same bits in every output file (the wall-clock and planning
//! times in metrics.json aside); another seed: another run.

use echelon::builtin::{BUILTINS, builtin};
use echelon::output::{write_events, write_metrics, write_trajectory};
use echelon::{Mission, Run};

fn files(mut run: Run) -> [Vec<u8>; 3] {
    run.metrics.wall_time_s = 0.0;
    run.metrics.planning_time_s = 0.0;
    let mut out = [Vec::new(), Vec::new(), Vec::new()];
    write_trajectory(&run, &mut out[0]).unwrap();
    write_events(&run, &mut out[1]).unwrap();
    write_metrics(&run, &mut out[2]).unwrap();
    out
}

#[test]
fn the_same_seed_gives_byte_identical_files() {
    for (name, _, _) in BUILTINS {
        let s = builtin(name).unwrap().unwrap();
        let a = files(Mission::new(s.clone()).unwrap().run());
        let b = files(Mission::new(s.clone()).unwrap().run());
        assert!(a == b, "{name}: two runs differ");
        let c = files(
            Mission::new(s.clone().with_seed(s.seed + 1).unwrap())
                .unwrap()
                .run(),
        );
        assert!(a[0] != c[0], "{name}: the seed changed nothing");
    }
}
