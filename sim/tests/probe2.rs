use topoq_sim::teacher::*;
use topoq_sim::*;

#[test]
#[ignore]
fn probe_teacher() {
    let mut env = DockingEnv::new(SimConfig::default()).unwrap();
    for start in [Start::A, Start::B, Start::C, Start::Random] {
        let (mut fit, mut geo, mut steps, n) = (0, 0, 0, 200);
        for seed in 0..n {
            env.reset(seed, start).unwrap();
            let mut t = Geometric::default();
            loop {
                let a = t.act(&env);
                let s = env.step(&a).unwrap();
                if s.terminated || s.truncated {
                    if s.info.outcome == Outcome::Docked { fit += 1; steps += s.info.steps; }
                    if s.info.geometric_docked { geo += 1; } else if s.info.outcome == Outcome::Docked && geo < 1000 {
                        let f = s.info.station.to_frame(&s.info.pose.position());
                        let he = topoq_sim::geometry::wrap_angle(s.info.pose.theta - s.info.station.facing_back()).to_degrees();
                        println!("mismatch {start:?} s={:.2} l={:.2} head={:.1} b_c={:.3} col={:.3}", f.s, f.l, he, s.info.fits.b_c, s.info.fits.max_colour());
                    }
                    if s.info.outcome != Outcome::Docked && seed < 200 && start != Start::Random { println!("fail {start:?} seed {seed} {:?} steps {}", s.info.outcome, s.info.steps); }
                    break;
                }
            }
        }
        println!("{start:?}: fit docked {fit}/{n}, geometric {geo}/{n}, mean steps {:.1}", steps as f64 / fit.max(1) as f64);
    }
}
