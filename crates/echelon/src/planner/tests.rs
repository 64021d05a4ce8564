//! The planner's examples: a wall with a gap, rooms with and without a door, low obstacles.

use glam::DVec2;

use super::*;

fn wall() -> Vec<Obstacle> {
    // A wall across x = 10 from y = -20 to 16, with a gap above it up to the second block.
    vec![
        Obstacle::Box {
            min: DVec3::new(9.0, -20.0, 0.0),
            max: DVec3::new(11.0, 16.0, 12.0),
        },
        Obstacle::Box {
            min: DVec3::new(9.0, 26.0, 0.0),
            max: DVec3::new(11.0, 40.0, 12.0),
        },
    ]
}

#[test]
fn astar_goes_through_the_gap_with_the_clearance_kept() {
    let obstacles = wall();
    let (start, goal) = (DVec3::new(0.0, 0.0, 5.0), DVec3::new(20.0, 0.0, 5.0));
    let path = plan_astar(start, goal, &obstacles, &[], 1.5, 1.5, 0.25).unwrap();
    assert_eq!(*path.waypoints.last().unwrap(), goal);
    let mut prev = start;
    for w in &path.waypoints {
        assert!(
            segment_clear(prev, *w, &obstacles, &[], 1.5, 1.5),
            "segment {prev} → {w} cuts a grown obstacle"
        );
        prev = *w;
    }
    // It must go over the wall's end at y = 16 (+3 clearance): at least that detour.
    let detour = 2.0 * ((10.0f64).powi(2) + 19.0f64.powi(2)).sqrt();
    assert!(
        path.length >= detour - 1.0 && path.length < detour * 1.2,
        "{}",
        path.length
    );
    // Round the grown wall end (a quarter circle) and no more.
    assert!(
        path.waypoints.len() <= 6,
        "pruned by line of sight: {:?}",
        path.waypoints
    );
}

/// A closed room around `goal` with a door of width `door` in its west wall.
fn room(goal: DVec3, door: f64) -> Vec<Obstacle> {
    let (c, h, t) = (goal.truncate(), 8.0, 1.0);
    let wall = |min: DVec2, max: DVec2| Obstacle::Box {
        min: min.extend(0.0),
        max: max.extend(12.0),
    };
    vec![
        wall(c + DVec2::new(-h, h), c + DVec2::new(h, h + t)),
        wall(c + DVec2::new(-h, -h - t), c + DVec2::new(h, -h)),
        wall(c + DVec2::new(h, -h - t), c + DVec2::new(h + t, h + t)),
        wall(
            c + DVec2::new(-h - t, -h - t),
            c + DVec2::new(-h, -door / 2.0),
        ),
        wall(
            c + DVec2::new(-h - t, door / 2.0),
            c + DVec2::new(-h, h + t),
        ),
    ]
}

#[test]
fn a_door_too_narrow_for_the_formation_has_no_path() {
    // Door 6 wide: a clearance of 1 + 1.5 on each side leaves 1; of 2 + 1.5, nothing.
    let goal = DVec3::new(30.0, 0.0, 5.0);
    let obstacles = room(goal, 6.0);
    let start = DVec3::new(0.0, 3.0, 5.0);
    assert!(plan_astar(start, goal, &obstacles, &[], 1.0, 1.5, 0.25).is_ok());
    assert_eq!(
        plan_astar(start, goal, &obstacles, &[], 2.0, 1.5, 0.25),
        Err(PlanError::NoPath(3.5))
    );
}

#[test]
fn an_enclosed_target_has_no_path() {
    let goal = DVec3::new(30.0, 0.0, 5.0);
    let closed = room(goal, 0.0);
    let r = plan_astar(
        DVec3::new(0.0, 0.0, 5.0),
        goal,
        &closed,
        &[],
        0.0,
        1.5,
        0.25,
    );
    assert_eq!(
        r,
        Err(PlanError::NoPath(1.5)),
        "even a single UAV cannot get in"
    );
}

#[test]
fn low_obstacles_leave_room_above() {
    let low = [Obstacle::Box {
        min: DVec3::new(9.0, -30.0, 0.0),
        max: DVec3::new(11.0, 30.0, 2.0),
    }];
    let (start, goal) = (DVec3::new(0.0, 0.0, 5.0), DVec3::new(20.0, 0.0, 5.0));
    let (path, _) = plan(PlannerKind::Auto, start, goal, &low, &[], 1.5, 1.5, 0.25);
    assert_eq!(
        path.unwrap().planner,
        "straight",
        "the wall top is 3 below the flight altitude"
    );
}
