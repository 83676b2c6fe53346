//! Truth, encoders and the clock out: one publisher per key, declared once.
//!
//! Publishers use `CongestionControl::Block` (zenoh's default for puts is `Drop`): a lockstep
//! run with no robot to wait for publishes as fast as the CPU goes, and a dropped clock tick
//! or truth sample would break lockstep and determinism. All keys keep the default priority,
//! so samples from this session arrive in the order they were put.

use std::sync::atomic::Ordering;

use atoc_bus::{Bus, BusError};
use atoc_protocol::{
    ClockTick, EncoderReading, Id, Message, TruthUav, TruthUgv, encode_checked, encoding_for,
};
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;

use super::error::ServiceError;
use crate::world::{UavTruth, UgvTruth};

pub(crate) struct Publishers {
    bus: Bus,
    robots: Vec<Id>,
    truth_uav: Publisher<'static>,
    truth_ugv: Vec<Publisher<'static>>,
    encoders: Vec<Publisher<'static>>,
    clock: Publisher<'static>,
}

async fn declare(bus: &Bus, key: String) -> Result<Publisher<'static>, ServiceError> {
    bus.session()
        .declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .await
        .map_err(ServiceError::zenoh)
}

pub(crate) fn truth_uav(u: &UavTruth) -> TruthUav {
    TruthUav {
        stamp_ns: u.t_ns,
        position_m: u.position_m,
        attitude_rad: u.euler_rad,
        velocity_mps: u.velocity_mps,
        body_rate_radps: u.body_rates_radps,
    }
}

impl Publishers {
    pub(crate) async fn declare(bus: &Bus, robots: &[Id]) -> Result<Self, ServiceError> {
        let keys = bus.keys();
        let mut truth_ugv = Vec::with_capacity(robots.len());
        let mut encoders = Vec::with_capacity(robots.len());
        for r in robots {
            truth_ugv.push(declare(bus, keys.truth_ugv(r)).await?);
            encoders.push(declare(bus, keys.encoders(r)).await?);
        }
        Ok(Self {
            bus: bus.clone(),
            robots: robots.to_vec(),
            truth_uav: declare(bus, keys.truth_uav()).await?,
            truth_ugv,
            encoders,
            clock: declare(bus, keys.clock()).await?,
        })
    }

    async fn put(p: &Publisher<'static>, bus: &Bus, msg: Message) -> Result<(), ServiceError> {
        let bytes = encode_checked(&msg, bus.format()).map_err(BusError::Invalid)?;
        p.put(bytes)
            .encoding(encoding_for(&msg, bus.format()))
            .await
            .map_err(ServiceError::zenoh)?;
        bus.stats().published.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// `truth/uav` then `truth/ugv/<robot>` for every robot, in config order.
    pub(crate) async fn truth(
        &self,
        uav: &UavTruth,
        ugvs: &[UgvTruth],
    ) -> Result<(), ServiceError> {
        Self::put(&self.truth_uav, &self.bus, truth_uav(uav).into()).await?;
        for g in ugvs {
            let msg = TruthUgv {
                stamp_ns: g.t_ns,
                robot: self.robots[g.robot].clone(),
                state: g.state,
            };
            Self::put(&self.truth_ugv[g.robot], &self.bus, msg.into()).await?;
        }
        Ok(())
    }

    /// One reading on `ugv/<robot>/encoders`: the quantized counts as angles.
    pub(crate) async fn encoder(
        &self,
        r: &crate::encoder::EncoderReading,
    ) -> Result<(), ServiceError> {
        let msg = EncoderReading {
            stamp_ns: r.t_ns,
            robot: self.robots[r.robot].clone(),
            angle_r_rad: r.angle_rad[0],
            angle_l_rad: r.angle_rad[1],
        };
        Self::put(&self.encoders[r.robot], &self.bus, msg.into()).await
    }

    pub(crate) async fn clock(&self, tick: ClockTick) -> Result<(), ServiceError> {
        Self::put(&self.clock, &self.bus, tick.into()).await
    }
}
