//! The docking experiment against a running `topoq-server` daemon (the
//! `remote` feature): a [`Policy`] whose decisions are an agent's steps on
//! a brain served over zenoh, through the `topoq-client` library.
//!
//! For the numbers of the embedded run, the daemon's brain must start from
//! the same `LearnerConfig`, seed included, and untrained: start the daemon
//! with `--brain NAME=CONFIG_FILE` whose `seed` equals `topoq-sim train
//! --seed`, and a fresh (or no) state directory. [`Remote::connect`]
//! checks what the daemon's `info` can tell (method, sensor dimension,
//! action axes, no learning yet) and refuses otherwise; the seed and the
//! other hyperparameters it cannot see.

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use topoq_client::{
    Agent, Client, Done, Info, Mode as WireMode, Suggestion as WireSuggestion, Version, Width,
};
use topoq_server::learn::config::{LearnerConfig, Method};
use topoq_server::learn::learner::{AnyLearner, Learner, Mode};
use topoq_server::learn::qlearn::End;
use topoq_server::learn::schedule;
use topoq_server::learn::suggestion::Suggestion;

use crate::experiment::{Policy, TeamBrain};

/// Per-request timeout: generous, a retry is safe (the daemon answers a
/// repeated (episode, seq) from its cache without learning twice).
const TIMEOUT: Duration = Duration::from_secs(10);
/// How long to wait for the daemon's brain to answer at all.
const CONNECT_WAIT: Duration = Duration::from_secs(30);

/// One agent of a remote brain, blocking on its own tokio runtime. Do not
/// call it from inside another tokio runtime.
pub struct Remote {
    // Field order is drop order: agent and client before the runtime.
    agent: Option<Agent>,
    client: Option<Client>,
    mode: Mode,
    config: LearnerConfig,
    /// Learning episodes this agent finished (the brain was fresh).
    learning_episodes: u64,
    /// A suggestion was put since the last step: that step must say it
    /// felt one, or the daemon refused it.
    advised: bool,
    rt: tokio::runtime::Runtime,
}

impl Remote {
    /// Connects to `endpoint`, checks that brain `brain` matches `config`
    /// and is untrained, and declares agent `agent_id` on it.
    pub fn connect(
        endpoint: &str,
        brain: &str,
        agent_id: &str,
        config: &LearnerConfig,
    ) -> anyhow::Result<Remote> {
        Self::resume(endpoint, brain, agent_id, config, 0)
    }

    /// [`Remote::connect`] for a run that continues: the brain must have
    /// exactly `episodes` episodes behind it (all of them this run's
    /// learning trials, e.g. before a daemon restart), so that the
    /// temperature schedule and the numbers go on where they stopped.
    pub fn resume(
        endpoint: &str,
        brain: &str,
        agent_id: &str,
        config: &LearnerConfig,
        episodes: u64,
    ) -> anyhow::Result<Remote> {
        let rt = runtime(2)?;
        let (client, agent) = rt.block_on(async {
            let client = connect(endpoint).await?;
            let b = client.brain(brain)?;
            // Declarations take a moment to propagate: retry until the
            // brain answers.
            let deadline = Instant::now() + CONNECT_WAIT;
            let info = loop {
                match b.info().await {
                    Ok(i) => break i,
                    Err(e) if Instant::now() < deadline => {
                        let _ = e;
                        tokio::time::sleep(Duration::from_millis(200)).await;
                    }
                    Err(e) => {
                        return Err(anyhow!(e))
                            .with_context(|| format!("brain {brain} at {endpoint}"))
                    }
                }
            };
            check_info(&info, config, episodes)?;
            let agent = b.agent(agent_id).await?;
            anyhow::Ok((client, agent))
        })?;
        Ok(Remote {
            agent: Some(agent),
            client: Some(client),
            mode: Mode::Learn,
            config: config.clone(),
            learning_episodes: episodes,
            advised: false,
            rt,
        })
    }

    fn agent(&mut self) -> &mut Agent {
        self.agent.as_mut().expect("agent open until drop")
    }

    /// Closes the agent and the session.
    pub fn close(mut self) -> anyhow::Result<()> {
        let (agent, client) = (self.agent.take(), self.client.take());
        self.rt.block_on(async {
            // The session closes even if the agent's close fails (its
            // unanswered end could not be sent): the first error is told.
            let agent = match agent {
                Some(a) => a.close().await.map_err(anyhow::Error::from),
                None => Ok(()),
            };
            let client = match client {
                Some(c) => c.close().await.map_err(anyhow::Error::from),
                None => Ok(()),
            };
            agent.and(client)
        })
    }
}

impl Drop for Remote {
    fn drop(&mut self) {
        let (agent, client) = (self.agent.take(), self.client.take());
        if agent.is_some() || client.is_some() {
            self.rt.block_on(async {
                if let Some(a) = agent {
                    let _ = a.close().await;
                }
                if let Some(c) = client {
                    let _ = c.close().await;
                }
            });
        }
    }
}

/// A runtime of its own for blocking callers (multi-thread: zenoh refuses
/// tokio's current-thread scheduler).
fn runtime(workers: usize) -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(workers)
        .enable_all()
        .build()
        .context("starting the tokio runtime")
}

/// A client session to `endpoint` with this module's request timeout.
async fn connect(endpoint: &str) -> anyhow::Result<Client> {
    Ok(Client::connect(endpoint)
        .await
        .with_context(|| format!("connecting to {endpoint}"))?
        .with_timeout(TIMEOUT))
}

/// The brains among `brains` that no learner at `endpoint` serves, in the
/// order given; when none is missing, each is checked as
/// [`Remote::connect`] does (method, sensors, axes, fresh). Asks every
/// learner's token for its brain list (one query, not one per brain), so
/// an experiment of many brains fails at once, with all the missing
/// names, before its runs begin.
pub fn missing_brains(
    endpoint: &str,
    brains: &[(String, LearnerConfig)],
) -> anyhow::Result<Vec<String>> {
    runtime(1)?.block_on(async {
        let client = connect(endpoint).await?;
        // As in `resume`: the daemon's declarations take a moment to reach
        // a new session.
        let deadline = Instant::now() + CONNECT_WAIT;
        let learners = loop {
            let l = client.learners().await?;
            if !l.is_empty() || Instant::now() >= deadline {
                break l;
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        };
        if learners.is_empty() {
            bail!("no topoq-server daemon answers at {endpoint}");
        }
        let served: std::collections::BTreeSet<&str> = learners
            .iter()
            .flat_map(|l| l.brains.iter().map(|b| b.as_str()))
            .collect();
        let missing: Vec<String> = brains
            .iter()
            .filter(|(name, _)| !served.contains(name.as_str()))
            .map(|(name, _)| name.clone())
            .collect();
        // The served ones are worth checking only once none is missing:
        // then a refusal is the whole story. Every brain is checked, so
        // that the refusal names all the brains to start afresh, not one
        // a try.
        let mut refused = Vec::new();
        if missing.is_empty() {
            for (name, config) in brains {
                let checked = async {
                    let info = client
                        .brain(name)?
                        .info()
                        .await
                        .with_context(|| format!("brain {name} at {endpoint}"))?;
                    check_info(&info, config, 0)
                }
                .await;
                if let Err(e) = checked {
                    refused.push((name.as_str(), e));
                }
            }
        }
        client.close().await?;
        let mut refused = refused.into_iter();
        if let Some((_, first)) = refused.next() {
            let others: Vec<&str> = refused.map(|(name, _)| name).collect();
            if others.is_empty() {
                return Err(first);
            }
            bail!(
                "{first:#} (and {} more of this run's brains are refused: {})",
                others.len(),
                others.join(", ")
            );
        }
        Ok(missing)
    })
}

/// Refuses a brain that cannot give the embedded run's numbers: another
/// method or shape, or another number of episodes than the `episodes` this
/// run has behind it (0 for a fresh run).
pub fn check_info(info: &Info, config: &LearnerConfig, episodes: u64) -> anyhow::Result<()> {
    let remote_method = serde_json::to_value(info.method)?;
    if remote_method.as_str() != Some(config.method.as_str()) {
        bail!(
            "brain {} runs method {remote_method}, the local configuration {}: start the daemon \
             with --brain {}=CONFIG_FILE holding this run's learner configuration",
            info.brain,
            config.method.as_str(),
            info.brain
        );
    }
    if info.sensor_dim != config.sensor_dim {
        bail!(
            "brain {} takes {} sensors, the local configuration {}",
            info.brain,
            info.sensor_dim,
            config.sensor_dim
        );
    }
    let local = AnyLearner::new(config.clone())?;
    let ours: Vec<_> = local
        .action_space()
        .axes()
        .iter()
        .map(|a| (a.name.clone(), a.min, a.max, a.cells, a.limit))
        .collect();
    let theirs: Vec<_> = info
        .axes
        .iter()
        .map(|a| (a.name.clone(), a.min, a.max, a.cells, a.limit))
        .collect();
    if ours != theirs {
        bail!(
            "brain {} has action axes {theirs:?} (name, min, max, cells, limit), the local \
             configuration {ours:?}: a brain keeps the axes it was made with (one saved by an \
             earlier version has speed [0, 4] and no limit), so start it afresh or \
             give this run the brain's configuration",
            info.brain
        );
    }
    if episodes > 0 {
        if info.episodes != episodes {
            bail!(
                "brain {} has {} episodes, this run expected {episodes} to continue from",
                info.brain,
                info.episodes
            );
        }
        return Ok(());
    }
    // A first step of an episode decides (and may draw the brain's random
    // numbers) without learning, so the decisions are checked too.
    if info.episodes != 0 || info.learner_steps != 0 || info.decisions != 0 {
        bail!(
            "brain {} is not fresh ({} episodes, {} learning steps, {} decisions): restart \
             the daemon with a fresh state directory for the embedded run's numbers",
            info.brain,
            info.episodes,
            info.learner_steps,
            info.decisions
        );
    }
    Ok(())
}

impl Policy for Remote {
    fn step(
        &mut self,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> anyhow::Result<Vec<f64>> {
        self.mode = mode;
        let wire = match mode {
            Mode::Learn => WireMode::Learn,
            Mode::Greedy => WireMode::Greedy,
        };
        let rt = self.rt.handle().clone();
        let agent = self.agent();
        agent.set_mode(wire);
        let reply = rt.block_on(agent.step(sensors, reward))?;
        if std::mem::take(&mut self.advised) && !reply.suggested {
            bail!(
                "the daemon did not apply the suggestion put before step {} of episode {} (it \
                 logs why and counts it in topoq_suggestions_rejected_total), so this run can no \
                 longer give the embedded run's numbers",
                reply.seq,
                reply.episode
            );
        }
        reply
            .action
            .ok_or_else(|| anyhow!("the daemon answered a step without an action"))
    }

    fn end(&mut self, sensors: &[f64], reward: f64, end: End) -> anyhow::Result<()> {
        let done = match end {
            End::Terminated => Done::Terminated,
            End::Truncated => Done::Truncated,
        };
        let rt = self.rt.handle().clone();
        rt.block_on(self.agent().end(sensors, reward, done))?;
        if self.mode == Mode::Learn {
            self.learning_episodes += 1;
        }
        Ok(())
    }

    /// The reply carries no temperature: computed from the configuration's
    /// schedule and the learning episodes this agent finished on the fresh
    /// brain.
    fn temperature(&self) -> f64 {
        temperature_after(&self.config, self.learning_episodes)
    }

    /// A put over this agent's own session, which the daemon applies
    /// before the agent's next step: the embedded run's order.
    fn suggest(&mut self, s: Suggestion) -> anyhow::Result<()> {
        let wire = WireSuggestion {
            v: Version,
            source: "topoq-sim".into(),
            center: s.center,
            width: Width::PerAxis(s.width),
            gain: s.gain,
            ttl_steps: s.ttl_steps,
        };
        let rt = self.rt.handle().clone();
        rt.block_on(self.agent().suggest(&wire))?;
        self.advised = true;
        Ok(())
    }
}

/// The temperature of a brain with `config` after `episodes` learning
/// episodes: the formula of `learn::schedule::temperature` (1 for random).
fn temperature_after(config: &LearnerConfig, episodes: u64) -> f64 {
    let e = &config.explore;
    match config.method {
        Method::Random => 1.0,
        Method::Nfq | Method::Discrete => {
            schedule::temperature(e.t_initial, e.t_min, e.halving_episodes, episodes)
        }
    }
}

/// Several robots sharing one remote brain, each as its own agent (and
/// zenoh session) `<prefix>-<i>`: the [`TeamBrain`] of
/// [`crate::experiment::shared_run_with`] over the service.
pub struct RemoteTeam {
    robots: Vec<Remote>,
}

impl RemoteTeam {
    /// Connects `robots` agents to the fresh brain `brain` at `endpoint`,
    /// checked against `config` as [`Remote::connect`] does.
    pub fn connect(
        endpoint: &str,
        brain: &str,
        prefix: &str,
        config: &LearnerConfig,
        robots: usize,
    ) -> anyhow::Result<RemoteTeam> {
        let robots = (0..robots)
            .map(|i| Remote::connect(endpoint, brain, &format!("{prefix}-{i}"), config))
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(RemoteTeam { robots })
    }

    /// Closes every agent and session.
    pub fn close(self) -> anyhow::Result<()> {
        self.robots.into_iter().try_for_each(Remote::close)
    }
}

impl TeamBrain for RemoteTeam {
    fn step(
        &mut self,
        robot: usize,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> anyhow::Result<Vec<f64>> {
        self.robots[robot].step(sensors, reward, mode)
    }

    fn end(&mut self, robot: usize, sensors: &[f64], reward: f64, end: End) -> anyhow::Result<()> {
        self.robots[robot].end(sensors, reward, end)
    }

    /// From the learning episodes all the team's agents finished.
    fn temperature(&self) -> f64 {
        let episodes = self.robots.iter().map(|r| r.learning_episodes).sum();
        match self.robots.first() {
            Some(r) => temperature_after(&r.config, episodes),
            None => 1.0,
        }
    }
}
