//! Episodes and training runs: a learner (any [`Learner`]) driving the
//! docking simulator, trial after trial, with greedy evaluations from the
//! fixed starts. Pure computation on seeds, so every run is reproducible.

use serde::{Deserialize, Serialize};
use topoq_server::learn::config::LearnerConfig;
use topoq_server::learn::learner::{AgentState, AnyLearner, Learner, Mode};
use topoq_server::learn::qlearn::End;

use topoq_server::learn::suggestion::Suggestion;

use crate::arena::SharedArena;
use crate::plot::TopViewEpisode;
use crate::reward::Outcome;
use crate::teacher::{Controller, Geometric};
use crate::world::Pose;
use crate::{DockingEnv, EnvError, SimConfig, Start};

/// One finished episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    pub steps: u32,
    /// Sum of the rewards of the episode.
    pub ret: f64,
    /// The fit-based reward said docked (+1 and terminal).
    pub docked: bool,
    /// The geometric ground truth said docked at the end.
    pub geometric_docked: bool,
    /// The exploration temperature T during the episode.
    pub temperature: f64,
    /// Turns the robot waited for room for this episode's station and
    /// start in a crowded shared arena ([`shared_run`]); 0 for a robot
    /// alone.
    #[serde(default)]
    pub waited: u32,
}

/// Derives the simulator seed of trial `trial` of run `seed`: decorrelated
/// streams for learner and simulator from one user seed.
pub fn episode_seed(seed: u64, stream: u64, trial: u64) -> u64 {
    // SplitMix64 finaliser over the combined key.
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(stream.wrapping_mul(0xBF58_476D_1CE4_E5B9))
        .wrapping_add(trial.wrapping_mul(0x94D0_49BB_1331_11EB));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// What drives the robot through an episode: the embedded learner
/// ([`Embedded`]) or, with the `remote` feature, an agent of a brain served
/// by a `topoq-server` daemon (`crate::remote::Remote`). The calls are the
/// learner's, in the same order, so both give the same numbers for the same
/// learner configuration.
pub trait Policy {
    /// One decision. `reward: None` starts a new episode; `Some(r)` is the
    /// reward of the previous action. Returns the action in axis units.
    fn step(
        &mut self,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> anyhow::Result<Vec<f64>>;
    /// Ends the episode with its last reward and the final sensors.
    fn end(&mut self, sensors: &[f64], reward: f64, end: End) -> anyhow::Result<()>;
    /// The exploration temperature T the next learning episode will use.
    fn temperature(&self) -> f64;
    /// Superimposes a suggestion on the field of the next decisions (a
    /// teacher's advice, the paper's section II ii).
    fn suggest(&mut self, _s: Suggestion) -> anyhow::Result<()> {
        anyhow::bail!("this policy takes no suggestions")
    }
}

/// The embedded learner as a [`Policy`]: a fresh [`AgentState`] every
/// episode, as [`run_episode`] always did.
pub struct Embedded<'a> {
    pub learner: &'a mut AnyLearner,
    agent: AgentState,
}

impl<'a> Embedded<'a> {
    pub fn new(learner: &'a mut AnyLearner) -> Self {
        Embedded {
            learner,
            agent: AgentState::default(),
        }
    }
}

impl Policy for Embedded<'_> {
    fn step(
        &mut self,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> anyhow::Result<Vec<f64>> {
        if reward.is_none() {
            // A new episode; suggestions made for its first decision stay.
            self.agent.abandon();
        }
        Ok(self
            .learner
            .step(&mut self.agent, sensors, reward, mode)?
            .action)
    }

    fn end(&mut self, sensors: &[f64], reward: f64, end: End) -> anyhow::Result<()> {
        let r = self.learner.end(&mut self.agent, sensors, reward, end);
        self.agent = AgentState::default();
        Ok(r?)
    }

    fn temperature(&self) -> f64 {
        self.learner.temperature()
    }

    fn suggest(&mut self, s: Suggestion) -> anyhow::Result<()> {
        Ok(self.learner.suggest(&mut self.agent, s)?)
    }
}

/// Runs one episode: the learner acts on each observation, learns from
/// each reward (in [`Mode::Learn`]), and closes the episode on the
/// terminal or truncated step. Returns the episode and the trajectory.
pub fn run_episode(
    learner: &mut AnyLearner,
    env: &mut DockingEnv,
    env_seed: u64,
    start: Start,
    mode: Mode,
) -> anyhow::Result<(Episode, Vec<Pose>)> {
    run_policy_episode(&mut Embedded::new(learner), env, env_seed, start, mode)
}

/// [`run_episode`] for any [`Policy`].
pub fn run_policy_episode<P: Policy + ?Sized>(
    policy: &mut P,
    env: &mut DockingEnv,
    env_seed: u64,
    start: Start,
    mode: Mode,
) -> anyhow::Result<(Episode, Vec<Pose>)> {
    run_taught_episode(policy, env, env_seed, start, mode, None)
}

/// [`run_policy_episode`] with an optional teacher, whose advice on the
/// true state goes into the policy's field before every decision.
pub fn run_taught_episode<P: Policy + ?Sized>(
    policy: &mut P,
    env: &mut DockingEnv,
    env_seed: u64,
    start: Start,
    mode: Mode,
    mut teacher: Option<&mut Teacher>,
) -> anyhow::Result<(Episode, Vec<Pose>)> {
    let temperature = match mode {
        Mode::Learn => policy.temperature(),
        Mode::Greedy => 0.0,
    };
    let mut x = env.reset(env_seed, start)?;
    let mut reward = None;
    let mut ret = 0.0;
    loop {
        if let Some(t) = teacher.as_deref_mut() {
            policy.suggest(t.advise(env))?;
        }
        let action = policy.step(x.as_slice(), reward, mode)?;
        let step = env.step(&action)?;
        ret += step.reward;
        if step.terminated || step.truncated {
            let end = if step.terminated {
                End::Terminated
            } else {
                End::Truncated
            };
            policy.end(step.observation.as_slice(), step.reward, end)?;
            let episode = Episode {
                steps: step.info.steps,
                ret,
                docked: step.info.outcome == Outcome::Docked,
                geometric_docked: step.info.geometric_docked,
                temperature,
                waited: 0,
            };
            return Ok((episode, env.trajectory().to_vec()));
        }
        x = step.observation;
        reward = Some(step.reward);
    }
}

/// Greedy success from one start over `episodes` episodes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub episodes: u32,
    /// Docked by the fit-based reward (the paper's, and the learner's).
    pub success: f64,
    pub mean_steps: f64,
    /// Docked by the geometric truth at the end: how many of the docks the
    /// learner was rewarded for are real ones.
    #[serde(default)]
    pub geometric_success: f64,
}

/// Evaluates a learner greedily (T = 0, no learning) from `start`.
pub fn evaluate(
    learner: &mut AnyLearner,
    env: &mut DockingEnv,
    seed: u64,
    start: Start,
    episodes: u32,
) -> anyhow::Result<Evaluation> {
    evaluate_policy(&mut Embedded::new(learner), env, seed, start, episodes)
}

/// [`evaluate`] for any [`Policy`].
pub fn evaluate_policy<P: Policy + ?Sized>(
    policy: &mut P,
    env: &mut DockingEnv,
    seed: u64,
    start: Start,
    episodes: u32,
) -> anyhow::Result<Evaluation> {
    let stream = 100 + start as u64;
    let (mut docked, mut geometric, mut steps) = (0u32, 0u32, 0u64);
    for i in 0..episodes {
        let (e, _) = run_policy_episode(
            policy,
            env,
            episode_seed(seed, stream, i as u64),
            start,
            Mode::Greedy,
        )?;
        docked += e.docked as u32;
        geometric += e.geometric_docked as u32;
        steps += e.steps as u64;
    }
    let share = |n: u32| n as f64 / episodes.max(1) as f64;
    Ok(Evaluation {
        episodes,
        success: share(docked),
        mean_steps: steps as f64 / episodes.max(1) as f64,
        geometric_success: share(geometric),
    })
}

/// The configuration of a whole experiment: the learner's and the
/// simulator's, one file for both (`--config FILE`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExperimentConfig {
    pub learner: LearnerConfig,
    pub sim: SimConfig,
}

/// A training run's trials and its greedy evaluations afterwards.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    pub seed: u64,
    pub trials: Vec<Episode>,
    pub random: Evaluation,
    pub a: Evaluation,
    pub b: Evaluation,
    pub c: Evaluation,
}

/// Trains a fresh learner for `trials` trials from random starts, then
/// evaluates it greedily from random starts and from A, B and C.
/// `progress` is called after every trial.
pub fn train_run(
    cfg: &ExperimentConfig,
    seed: u64,
    trials: u32,
    eval_episodes: u32,
    progress: impl FnMut(u32, &Episode),
) -> anyhow::Result<(RunResult, AnyLearner)> {
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = seed;
    let mut learner = AnyLearner::new(lcfg)?;
    let result = train_policy(
        &mut Embedded::new(&mut learner),
        &cfg.sim,
        seed,
        trials,
        eval_episodes,
        progress,
    )?;
    Ok((result, learner))
}

/// [`train_run`] for any [`Policy`], which must be fresh (untrained) and
/// seeded with `seed` for the numbers to be those of [`train_run`].
pub fn train_policy<P: Policy + ?Sized>(
    policy: &mut P,
    sim: &SimConfig,
    seed: u64,
    trials: u32,
    eval_episodes: u32,
    progress: impl FnMut(u32, &Episode),
) -> anyhow::Result<RunResult> {
    train_taught(policy, sim, seed, trials, None, eval_episodes, progress)
}

/// [`train_policy`] where `teacher`, if given, advises during the first
/// `.1` trials; the greedy evaluations come after all trials, unadvised.
pub fn train_taught<P: Policy + ?Sized>(
    policy: &mut P,
    sim: &SimConfig,
    seed: u64,
    trials: u32,
    mut teacher: Option<(Teacher, u32)>,
    eval_episodes: u32,
    mut progress: impl FnMut(u32, &Episode),
) -> anyhow::Result<RunResult> {
    let mut env = DockingEnv::new(sim.clone())?;
    let mut episodes = Vec::with_capacity(trials as usize);
    for t in 0..trials {
        let advice = teacher
            .as_mut()
            .and_then(|(teacher, taught)| (t < *taught).then_some(teacher));
        let (e, _) = run_taught_episode(
            policy,
            &mut env,
            episode_seed(seed, 1, t as u64),
            Start::Random,
            Mode::Learn,
            advice,
        )?;
        progress(t, &e);
        episodes.push(e);
    }
    Ok(RunResult {
        seed,
        trials: episodes,
        random: evaluate_policy(policy, &mut env, seed, Start::Random, eval_episodes)?,
        a: evaluate_policy(policy, &mut env, seed, Start::A, eval_episodes)?,
        b: evaluate_policy(policy, &mut env, seed, Start::B, eval_episodes)?,
        c: evaluate_policy(policy, &mut env, seed, Start::C, eval_episodes)?,
    })
}

/// A teacher: a controller that sees the true geometry, whose action goes
/// into the learner's field as an excitatory suggestion for one decision.
/// The learner still decides (its Q part and exploration compete with the
/// advice) and learns from what it actually did.
#[derive(Clone, Debug)]
pub struct Teacher {
    pub controller: Geometric,
    /// Height of the advice blob, against the Q part's [0, 1].
    pub gain: f64,
    /// Blob width per action axis, in action units.
    pub width: Vec<f64>,
}

impl Teacher {
    /// The advice for the environment's current state.
    pub fn advise(&mut self, env: &DockingEnv) -> Suggestion {
        Suggestion {
            center: self.controller.act(env).to_vec(),
            width: self.width.clone(),
            gain: self.gain,
            ttl_steps: 1,
        }
    }
}

/// [`train_run`] where `teacher` advises during the first `taught` trials
/// and then stops; the greedy evaluations come after all trials, without
/// the teacher, so they show what the learner kept.
pub fn teach_run(
    cfg: &ExperimentConfig,
    seed: u64,
    trials: u32,
    taught: u32,
    teacher: &Teacher,
    eval_episodes: u32,
    progress: impl FnMut(u32, &Episode),
) -> anyhow::Result<RunResult> {
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = seed;
    let mut learner = AnyLearner::new(lcfg)?;
    train_taught(
        &mut Embedded::new(&mut learner),
        &cfg.sim,
        seed,
        trials,
        Some((teacher.clone(), taught)),
        eval_episodes,
        progress,
    )
}

/// The one brain a team of robots shares: the embedded learner with an
/// episode state per robot ([`EmbeddedTeam`]) or, with the `remote`
/// feature, one agent per robot on a daemon's brain
/// (`crate::remote::RemoteTeam`). The calls are the learner's, in the same
/// order, so both give the same numbers.
pub trait TeamBrain {
    /// One decision of robot `robot` (`reward: None` starts its episode).
    fn step(
        &mut self,
        robot: usize,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> anyhow::Result<Vec<f64>>;
    /// Ends robot `robot`'s episode.
    fn end(&mut self, robot: usize, sensors: &[f64], reward: f64, end: End) -> anyhow::Result<()>;
    /// The temperature the next learning episode of any robot will use.
    fn temperature(&self) -> f64;
}

/// The embedded learner shared by `agents.len()` robots.
pub struct EmbeddedTeam {
    pub learner: AnyLearner,
    agents: Vec<AgentState>,
}

impl EmbeddedTeam {
    pub fn new(learner: AnyLearner, robots: usize) -> Self {
        EmbeddedTeam {
            learner,
            agents: vec![AgentState::default(); robots],
        }
    }
}

impl TeamBrain for EmbeddedTeam {
    fn step(
        &mut self,
        robot: usize,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> anyhow::Result<Vec<f64>> {
        let agent = &mut self.agents[robot];
        Ok(self.learner.step(agent, sensors, reward, mode)?.action)
    }

    fn end(&mut self, robot: usize, sensors: &[f64], reward: f64, end: End) -> anyhow::Result<()> {
        let r = self
            .learner
            .end(&mut self.agents[robot], sensors, reward, end);
        self.agents[robot] = AgentState::default();
        Ok(r?)
    }

    fn temperature(&self) -> f64 {
        self.learner.temperature()
    }
}

/// One robot of a [`shared_run`]: where its episode stands.
struct Robot {
    x: crate::env::Observation,
    reward: Option<f64>,
    ret: f64,
    temperature: f64,
    episodes: Vec<Episode>,
    /// Turns this robot has waited for room for its next episode (0 when
    /// it is in one).
    waited: u32,
    /// Turns the episode in progress waited before it began.
    waited_before: u32,
}

/// Turns a robot of a shared arena waits for room for its next episode,
/// drawing a fresh station and start on each, before the run fails. A
/// reset can find no room only because of where the others are just then
/// (one arena held the whole team at the start, [`SharedArena::room`]), so
/// a robot waits at its station while they move on, as a real one would,
/// rather than ending every robot's run.
pub const MAX_WAIT_TURNS: u32 = 1000;

/// The simulator seed of robot `r`'s `waited`-th fresh draw for its trial
/// `trial` (a stream of its own, so that a run in which nobody waits draws
/// exactly as before).
fn wait_seed(seed: u64, r: usize, trial: u64, waited: u32) -> u64 {
    episode_seed(
        episode_seed(seed, 5000 + r as u64, trial),
        u64::from(waited),
        0,
    )
}

/// Where the robots of a [`shared_run`] live.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Layout {
    /// All in one arena, each with its own station: they see each other and
    /// each other's stations, and bump into them ([`SharedArena`]).
    #[default]
    OneArena,
    /// Each alone in its own copy of the arena.
    Separate,
}

/// `robots` robots learn at once on one shared learner (one brain), each
/// with its own station and episode state, stepping in turn, so every robot
/// learns from all robots' experience. Robot 0's trials use the seeds of
/// [`train_run`]'s trials; with one robot this is [`train_run`]'s training.
/// Returns each robot's `trials` trials.
pub fn shared_run(
    cfg: &ExperimentConfig,
    seed: u64,
    robots: usize,
    trials: u32,
    layout: Layout,
    progress: impl FnMut(),
) -> anyhow::Result<Vec<Vec<Episode>>> {
    shared_run_learner(cfg, seed, robots, trials, layout, progress).map(|(trials, _)| trials)
}

/// [`shared_run`], also handing back the shared learner as it ends.
pub fn shared_run_learner(
    cfg: &ExperimentConfig,
    seed: u64,
    robots: usize,
    trials: u32,
    layout: Layout,
    progress: impl FnMut(),
) -> anyhow::Result<(Vec<Vec<Episode>>, AnyLearner)> {
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = seed;
    let mut team = EmbeddedTeam::new(AnyLearner::new(lcfg)?, robots);
    let trials = shared_run_with(&mut team, &cfg.sim, seed, robots, trials, layout, progress)?;
    Ok((trials, team.learner))
}

/// [`shared_run`] on any [`TeamBrain`] of `robots` robots (fresh, with the
/// learner configuration's seed equal to `seed` for [`shared_run`]'s
/// numbers).
pub fn shared_run_with<B: TeamBrain + ?Sized>(
    brain: &mut B,
    sim: &SimConfig,
    seed: u64,
    robots: usize,
    trials: u32,
    layout: Layout,
    mut progress: impl FnMut(),
) -> anyhow::Result<Vec<Vec<Episode>>> {
    anyhow::ensure!(robots > 0, "at least one robot");
    let stream = |r: usize| if r == 0 { 1 } else { 1000 + r as u64 };
    let mut arena = match layout {
        Layout::OneArena => SharedArena::new(sim.clone(), robots)?,
        Layout::Separate => SharedArena::separate(sim.clone(), robots)?,
    };
    // A robot's first draw for trial t: its observation, or None when it
    // must wait for room (only the others can be in its way).
    let may_wait = layout == Layout::OneArena && robots > 1;
    let first_draw = |arena: &mut SharedArena, r: usize, t: u64| {
        let x = arena.reset(r, episode_seed(seed, stream(r), t), Start::Random);
        match x {
            Err(EnvError::NoValidStart(_)) if may_wait => Ok(None),
            x => x.map(Some),
        }
    };
    let mut team = Vec::with_capacity(robots);
    for r in 0..robots {
        let x = first_draw(&mut arena, r, 0)?;
        team.push(Robot {
            waited: u32::from(x.is_none()),
            waited_before: 0,
            // A waiting robot's observation is replaced before it acts.
            x: x.unwrap_or_else(|| arena.robot(r).observation()),
            reward: None,
            ret: 0.0,
            temperature: brain.temperature(),
            episodes: Vec::with_capacity(trials as usize),
        });
    }
    while team.iter().any(|r| r.episodes.len() < trials as usize) {
        for (r, robot) in team.iter_mut().enumerate() {
            if robot.episodes.len() >= trials as usize {
                continue;
            }
            if robot.waited > 0 {
                let t = robot.episodes.len() as u64;
                let draw = wait_seed(seed, r, t, robot.waited);
                match arena.reset(r, draw, Start::Random) {
                    Ok(x) => {
                        robot.x = x;
                        robot.waited_before = robot.waited;
                        robot.waited = 0;
                    }
                    Err(EnvError::NoValidStart(_)) if robot.waited < MAX_WAIT_TURNS => {
                        robot.waited += 1;
                        continue;
                    }
                    Err(EnvError::NoValidStart(_)) => anyhow::bail!(
                        "robot {r} found no room for its station and start for its trial {t} \
                         in {MAX_WAIT_TURNS} turns of waiting: {robots} robots crowd this \
                         arena; use fewer robots, separate arenas or a larger sim.arena"
                    ),
                    Err(e) => return Err(e.into()),
                }
            }
            let action = brain.step(r, robot.x.as_slice(), robot.reward, Mode::Learn)?;
            let step = arena.step(r, &action)?;
            robot.ret += step.reward;
            if !(step.terminated || step.truncated) {
                robot.x = step.observation;
                robot.reward = Some(step.reward);
                continue;
            }
            let end = if step.terminated {
                End::Terminated
            } else {
                End::Truncated
            };
            brain.end(r, step.observation.as_slice(), step.reward, end)?;
            robot.episodes.push(Episode {
                steps: step.info.steps,
                ret: robot.ret,
                docked: step.info.outcome == Outcome::Docked,
                geometric_docked: step.info.geometric_docked,
                temperature: robot.temperature,
                waited: std::mem::take(&mut robot.waited_before),
            });
            progress();
            let t = robot.episodes.len() as u64;
            robot.reward = None;
            robot.ret = 0.0;
            robot.temperature = brain.temperature();
            if t < trials as u64 {
                match first_draw(&mut arena, r, t)? {
                    Some(x) => robot.x = x,
                    None => robot.waited = 1,
                }
            }
        }
    }
    Ok(team.into_iter().map(|r| r.episodes).collect())
}

/// The simulator seed of robot `r`'s start in [`shared_greedy_round`].
fn greedy_round_seed(seed: u64, r: usize) -> u64 {
    episode_seed(seed, 300 + r as u64, 0)
}

/// How many of `robots` robots [`shared_greedy_round`] with `seed` can
/// place in one arena: it places robot 0, 1, ... in turn, each clear of
/// those before, so the first that finds no room ends the count (a team
/// that trained in separate arenas may not all fit in one).
pub fn shared_greedy_room(sim: &SimConfig, seed: u64, robots: usize) -> Result<usize, EnvError> {
    let mut arena = SharedArena::new(sim.clone(), robots)?;
    for r in 0..robots {
        match arena.reset(r, greedy_round_seed(seed, r), Start::Random) {
            Ok(_) => {}
            Err(EnvError::NoValidStart(_)) => return Ok(r),
            Err(e) => return Err(e),
        }
    }
    Ok(robots)
}

/// One greedy trial of `robots` robots at once in one arena, on a learned
/// `learner`: each from a random start at its own station, stepping in
/// turn until all have ended. Their stations, trajectories and outcomes,
/// for a top view of the arena they shared. Fails if they do not all fit
/// ([`shared_greedy_room`] says how many do).
pub fn shared_greedy_round(
    learner: &mut AnyLearner,
    sim: &SimConfig,
    seed: u64,
    robots: usize,
) -> anyhow::Result<Vec<TopViewEpisode>> {
    let mut arena = SharedArena::new(sim.clone(), robots)?;
    let mut agents = Vec::with_capacity(robots);
    for r in 0..robots {
        let x = arena.reset(r, greedy_round_seed(seed, r), Start::Random)?;
        agents.push((AgentState::default(), Some(x), None::<bool>));
    }
    while agents.iter().any(|a| a.2.is_none()) {
        for (r, (agent, x, docked)) in agents.iter_mut().enumerate() {
            let Some(obs) = x.take() else { continue };
            let d = learner.step(agent, obs.as_slice(), None, Mode::Greedy)?;
            let step = arena.step(r, &d.action)?;
            if step.terminated || step.truncated {
                *docked = Some(step.info.outcome == Outcome::Docked);
            } else {
                *x = Some(step.observation);
            }
        }
    }
    Ok(agents
        .iter()
        .enumerate()
        .map(|(r, a)| TopViewEpisode {
            station: arena.robot(r).station(),
            trajectory: arena.robot(r).trajectory().to_vec(),
            docked: a.2 == Some(true),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drives straight ahead at full speed: from A that docks.
    struct Straight;

    impl Policy for Straight {
        fn step(&mut self, _: &[f64], _: Option<f64>, _: Mode) -> anyhow::Result<Vec<f64>> {
            Ok(vec![0.0, 4.0])
        }
        fn end(&mut self, _: &[f64], _: f64, _: End) -> anyhow::Result<()> {
            Ok(())
        }
        fn temperature(&self) -> f64 {
            0.0
        }
        fn suggest(&mut self, _: Suggestion) -> anyhow::Result<()> {
            Ok(())
        }
    }

    /// A docking counts as one by the reward function's outcome, not by
    /// the reward's value: with a docking reward configured below 1 the
    /// success rates once read 0.
    #[test]
    fn a_docking_counts_whatever_the_docking_reward() {
        for reward_docked in [1.0, 0.5] {
            let mut config = SimConfig::default();
            config.reward.reward_docked = reward_docked;
            let mut env = DockingEnv::new(config).unwrap();
            let (ep, _) =
                run_policy_episode(&mut Straight, &mut env, 1, Start::A, Mode::Greedy).unwrap();
            assert!(ep.docked, "reward_docked {reward_docked}: {ep:?}");
            assert!(ep.geometric_docked, "{ep:?}");
        }
    }
}
