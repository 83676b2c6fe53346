//! Scores the chase from the truth streams while the run goes on.

use std::collections::BTreeMap;

use atoc_bus::{Bus, BusError, Inbox};
use atoc_protocol::Message;

use crate::chase_metrics::{ChaseMetrics, ChaseScore};

pub struct Recorder {
    inbox: Inbox,
    transient_s: f64,
    min_speed_mps: f64,
    last_uav: Option<(u64, [f64; 2], [f64; 2])>,
    per_robot: BTreeMap<String, ChaseMetrics>,
}

impl Recorder {
    pub async fn start(bus: &Bus, transient_s: f64, min_speed_mps: f64) -> Result<Self, BusError> {
        let keys = bus.keys();
        let inbox = bus
            .subscribe_all(&[&keys.truth_uav(), &keys.truth_ugv_all()])
            .await?;
        Ok(Self {
            inbox,
            transient_s,
            min_speed_mps,
            last_uav: None,
            per_robot: BTreeMap::new(),
        })
    }

    /// Consume everything received so far.
    pub fn drain(&mut self) {
        while let Some(r) = self.inbox.try_recv() {
            self.add(&r.msg);
        }
    }

    fn add(&mut self, msg: &Message) {
        match msg {
            Message::TruthUav(u) => {
                self.last_uav = Some((
                    u.stamp_ns,
                    [u.position_m[0], u.position_m[1]],
                    [u.velocity_mps[0], u.velocity_mps[1]],
                ));
            }
            Message::TruthUgv(g) => {
                // World-sim publishes the UAV first at every stamp: pair samples of one time.
                if let Some((t_ns, xy, vxy)) = self.last_uav
                    && t_ns == g.stamp_ns
                {
                    let (transient, min_speed) = (self.transient_s, self.min_speed_mps);
                    self.per_robot
                        .entry(g.robot.to_string())
                        .or_insert_with(|| ChaseMetrics::new(transient, min_speed))
                        .add(
                            t_ns as f64 * 1e-9,
                            xy,
                            vxy,
                            [g.state[0], g.state[1], g.state[2]],
                        );
                }
            }
            _ => {}
        }
    }

    pub fn scores(&self) -> BTreeMap<String, ChaseScore> {
        self.per_robot
            .iter()
            .map(|(k, m)| (k.clone(), m.score()))
            .collect()
    }
}
