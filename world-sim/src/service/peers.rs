//! Before tick 0: wait (bounded) for every robot's agent (`alive/agent/<robot>`) and at least
//! one compute node (`alive/compute-node/*`), so the first periods are not lost to start-up
//! order. A liveliness subscriber with history sees the tokens already declared and those
//! that come later; after the wait the run starts anyway, with a warning naming who is missing.
//!
//! With no configured robots (`auto_robots`) the robots are the agents themselves: the wait
//! ends once at least one agent and one node are up and no agent has come or gone for
//! [`AUTO_SETTLE`].

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use atoc_bus::Bus;
use atoc_protocol::{Id, KeyKind, Role};
use tokio::sync::watch;
use zenoh::sample::SampleKind;

use super::error::ServiceError;
use super::shutdown::shutdown_requested;

/// `auto_robots`: how long the set of live agents must stay unchanged before the run starts.
pub(crate) const AUTO_SETTLE: Duration = Duration::from_secs(2);

/// Who was seen alive when the wait ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct Peers {
    pub agents: BTreeSet<Id>,
    pub nodes: BTreeSet<Id>,
    /// When agents were missing: the agents live on other worlds, by world (the usual cause
    /// is a service started with another `--world`).
    pub agents_elsewhere: BTreeMap<String, Vec<String>>,
}

impl Peers {
    fn missing_agents<'a>(&'a self, robots: &'a [Id]) -> Vec<&'a Id> {
        robots
            .iter()
            .filter(|r| !self.agents.contains(*r))
            .collect()
    }
    fn complete(&self, robots: &[Id]) -> bool {
        self.missing_agents(robots).is_empty() && !self.nodes.is_empty()
    }
    /// `auto_robots`: someone to simulate and a node, settled.
    fn settled(&self, since: tokio::time::Instant) -> bool {
        !self.agents.is_empty() && !self.nodes.is_empty() && since.elapsed() >= AUTO_SETTLE
    }
}

/// Returns when every robot has an agent and a compute node is up (with `robots` `None`: when
/// the live agents have settled), after `wait`, or on shutdown.
pub(crate) async fn wait_for_peers(
    bus: &Bus,
    robots: Option<&[Id]>,
    wait: Duration,
    shutdown: &mut watch::Receiver<bool>,
) -> Result<Peers, ServiceError> {
    let mut peers = Peers::default();
    if wait.is_zero() {
        return Ok(peers);
    }
    let keys = bus.keys().clone();
    let sub = bus
        .session()
        .liveliness()
        .declare_subscriber(format!("{}/alive/**", keys.prefix()))
        .history(true)
        .await
        .map_err(ServiceError::zenoh)?;
    let deadline = tokio::time::Instant::now() + wait;
    let mut changed = tokio::time::Instant::now();
    let done = |p: &Peers, since| match robots {
        Some(r) => p.complete(r),
        None => p.settled(since),
    };
    while !done(&peers, changed) {
        let settle = changed + AUTO_SETTLE;
        let sample = tokio::select! {
            s = sub.recv_async() => match s {
                Ok(s) => s,
                Err(_) => break,
            },
            _ = tokio::time::sleep_until(settle), if robots.is_none() => continue,
            _ = tokio::time::sleep_until(deadline) => break,
            _ = shutdown_requested(shutdown) => break,
        };
        let Ok(KeyKind::Alive { role, id }) = keys.parse(sample.key_expr().as_str()) else {
            continue;
        };
        let set = match role {
            Role::Agent => &mut peers.agents,
            Role::ComputeNode => &mut peers.nodes,
            _ => continue,
        };
        match sample.kind() {
            SampleKind::Put => {
                tracing::debug!(%role, %id, "alive");
                set.insert(id);
            }
            SampleKind::Delete => {
                tracing::debug!(%role, %id, "gone");
                set.remove(&id);
            }
        }
        if role == Role::Agent {
            changed = tokio::time::Instant::now();
        }
    }
    let auto: Vec<Id> = peers.agents.iter().cloned().collect();
    let robots = robots.unwrap_or(&auto);
    if *shutdown.borrow() {
        tracing::debug!("shutdown while waiting for peers");
    } else if peers.complete(robots) {
        tracing::info!(
            agents = peers.agents.len(),
            nodes = peers.nodes.len(),
            "peers alive"
        );
    } else {
        let missing: Vec<String> = peers
            .missing_agents(robots)
            .iter()
            .map(|i| i.to_string())
            .collect();
        if !missing.is_empty() {
            peers.agents_elsewhere = agents_on_other_worlds(bus).await;
        }
        tracing::warn!(
            world = %keys.world(),
            ?missing,
            compute_nodes = peers.nodes.len(),
            agents_on_other_worlds = ?peers.agents_elsewhere,
            waited_s = wait.as_secs_f64(),
            "starting without every agent and a compute node (agents and nodes must join this \
             world: --world / ATOC_WORLD)"
        );
    }
    Ok(peers)
}

/// Agents live on any world but this one, by world.
async fn agents_on_other_worlds(bus: &Bus) -> BTreeMap<String, Vec<String>> {
    let here = bus.keys().world();
    let mut out: BTreeMap<String, Vec<String>> = BTreeMap::new();
    match bus
        .live_any_world(Role::Agent, Duration::from_millis(300))
        .await
    {
        Ok(found) => {
            for (world, id) in found.into_iter().filter(|(w, _)| w != here) {
                out.entry(world.into_string())
                    .or_default()
                    .push(id.into_string());
            }
        }
        Err(e) => tracing::debug!(error = %e, "listing agents on other worlds"),
    }
    out
}
