//! A flight stepped from outside is the flight `flight::fly` flies: the same controller
//! driving an `Episode` through rotor speeds meets the same states, noise and holds, and the
//! episode's causal λ and Δ agree with the flight's on a path that never comes back near itself.

use dqmr::control::Output;
use dqmr::flight;
use dqmr::scenario::{ControllerKind, Scenario};

const TEXT: &str = "duration = 12.0\nseed = 3\n[vehicle]\npreset = \"neo11-tilted\"\n[timing]\nt0 = 1.0\n\
    [path]\nshape = \"circle\"\nradius = 1.5\nzeta = 0.4\nduration = 10.0\n\
    [[disturbances]]\nkind = \"hold\"\nstart = 3.0\nduration = 1.0\n\
    [[disturbances]]\nkind = \"wind\"\nvelocity = [1.0, 0.0, 0.0]\n[sensor_noise]\nposition = 0.001\n";

#[test]
fn an_episode_driven_by_a_builtin_is_the_builtins_flight() {
    let s = Scenario::from_toml(TEXT).unwrap();
    let flown = flight::fly(&s, ControllerKind::Regulation).unwrap();
    let mut controller = s.controller(ControllerKind::Regulation).unwrap();
    let mut e = flight::Episode::new(&s, s.spec().seed).unwrap();
    let mut k = 0;
    while !e.done() {
        assert_eq!(e.state().to_vector(), flown.flight.log.states[k].to_vector(), "step {k}");
        let errors = e.errors();
        assert!((errors.lambda - flown.errors.lambda[k]).abs() < 1e-9, "λ at step {k}");
        assert!((errors.delta - flown.errors.delta[k]).abs() < 1e-9, "Δ at step {k}");
        assert_eq!(e.held(), flown.flight.log.held[k]);
        let cmd = controller.command(e.time(), e.estimate()).unwrap();
        e.step(Output::Speeds(cmd.speeds)).unwrap();
        k += 1;
    }
    assert_eq!(k, flown.flight.log.len());
    assert!(e.ended().is_none() && e.step(Output::Speeds(Default::default())).is_err());
}

#[test]
fn many_episodes_on_threads_are_each_the_same_as_alone() {
    // Enough episodes for the pool to split them into several tasks.
    const N: u64 = 100;
    let s = Scenario::from_toml(TEXT).unwrap();
    let hover = s.vehicle().hover_speeds_with_gravity(s.spec().gravity).unwrap();
    let output = |seed: u64| Output::Speeds(hover * (1.0 + 0.001 * seed as f64));
    let alone: Vec<_> = (0..N)
        .map(|seed| {
            let mut e = flight::Episode::new(&s, seed).unwrap();
            for _ in 0..100 {
                e.step(output(seed)).unwrap();
            }
            e.state().to_vector()
        })
        .collect();
    let mut together = flight::Episodes::new((0..N).map(|seed| flight::Episode::new(&s, seed).unwrap()).collect(), 2).unwrap();
    let outputs: Vec<_> = (0..N).map(output).collect();
    for _ in 0..100 {
        assert!(together.step(&outputs).iter().all(|s| *s == flight::Standing::Flying));
    }
    for (e, x) in together.episodes.iter().zip(&alone) {
        assert_eq!(&e.state().to_vector(), x);
    }
    // Different seeds draw different sensor noise.
    assert_ne!(together.episodes[0].estimate().to_vector(), together.episodes[1].estimate().to_vector());
}
