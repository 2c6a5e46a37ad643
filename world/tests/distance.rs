//! Push distances `D_g` and base rewards (docs/design.md §3).

use world::distance::{UNREACHABLE, solo_push};
use world::{Action, Cell, DistanceTables, Goal, Layout};

fn free_cells(l: &Layout) -> Vec<Cell> {
    (0..l.cells() as u8)
        .map(Cell)
        .filter(|&c| l.landmark_at(c).is_none())
        .collect()
}

fn layouts() -> Vec<Layout> {
    ["tiny", "small", "paper"].map(|n| Layout::builtin(n).unwrap()).to_vec()
}

#[test]
fn zero_exactly_next_to_the_landmark() {
    for l in layouts() {
        let d = DistanceTables::new(&l);
        for g in Goal::ALL {
            for r in free_cells(&l) {
                for o in free_cells(&l).into_iter().filter(|&o| o != r) {
                    let next_to = l.adjacent(o, l.landmark(g.landmark()));
                    assert_eq!(d.distance(g, r, o) == Some(0), next_to, "{g} robot {r:?} object {o:?}");
                }
            }
        }
    }
}

#[test]
fn obeys_the_shortest_path_equation() {
    for l in layouts() {
        let d = DistanceTables::new(&l);
        for g in Goal::ALL {
            for r in free_cells(&l) {
                for o in free_cells(&l).into_iter().filter(|&o| o != r) {
                    let here = d.distance(g, r, o);
                    if here == Some(0) {
                        continue;
                    }
                    let best = Action::ALL[1..]
                        .iter()
                        .filter_map(|&a| {
                            let (r2, o2) = solo_push(&l, r, o, a);
                            d.distance(g, r2, o2)
                        })
                        .min();
                    assert_eq!(here, best.map(|b| b + 1), "{g} robot {r:?} object {o:?}");
                }
            }
        }
    }
}

#[test]
fn object_in_a_corner_is_unreachable_with_zero_reward() {
    let l = Layout::builtin("small").unwrap();
    let d = DistanceTables::new(&l);
    let corner = l.cell(4, 4).unwrap();
    let robot = l.cell(3, 4).unwrap();
    assert_eq!(d.distance(Goal::WaterTree, robot, corner), None);
    assert_eq!(
        d.table(Goal::WaterTree)[robot.index() * l.cells() + corner.index()],
        UNREACHABLE
    );
    assert_eq!(d.reward(Goal::WaterTree, robot, corner), 0.0);
}

#[test]
fn rewards_are_dense_and_peak_at_the_goal() {
    for l in layouts() {
        let d = DistanceTables::new(&l);
        let s = l.start();
        for g in Goal::ALL {
            for k in 0..2 {
                let b = d.base_reward(&s, g, k);
                assert!(b > 0.0 && b < 1.0, "{g} robot {k}: b = {b}");
                let dist = d.distance(g, s.robots[k], s.objects[g.object().index()]).unwrap();
                assert_eq!(b, 1.0 - f32::from(dist) / f32::from(d.delta()));
            }
        }
        let max = Goal::ALL
            .iter()
            .flat_map(|&g| d.table(g).iter().copied())
            .filter(|&x| x != UNREACHABLE)
            .max();
        assert_eq!(max, Some(d.delta()));
    }
}

#[test]
fn paper_world_distances_by_hand() {
    let l = Layout::builtin("paper").unwrap();
    let d = DistanceTables::new(&l);
    // The log at (8,3), right under the fire (8,2): done.
    let c = |x, y| l.cell(x, y).unwrap();
    assert_eq!(d.distance(Goal::LogFire, c(0, 0), c(8, 3)), Some(0));
    // Robot under the log at (8,5), pushing it up twice: (8,4) then (8,3).
    assert_eq!(d.distance(Goal::LogFire, c(8, 6), c(8, 5)), Some(2));
    // From beside the log, the robot first walks (9,6), (8,6), then pushes twice.
    assert_eq!(d.distance(Goal::LogFire, c(9, 5), c(8, 5)), Some(4));
}
