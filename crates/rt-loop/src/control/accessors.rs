//! The loop's accessors: state, configuration, parts, and the runner's timing.

use std::sync::Arc;

use ergo_model::AnyModel;
use ergo_telemetry::{LoopState, TelemetrySample};

use super::{ControlLoop, CycleTiming};
use crate::config::LoopConfig;
use crate::io::{Feedback, RollerIo};
use crate::protocol_run::ProtocolRunner;
use crate::sequencer::{DriveSequencer, WaitPhase};
use crate::shared::LoopShared;
use crate::sink::TelemetrySink;
use crate::RuntimeInputs;
use ergo_model::World;

impl<IO: RollerIo, S: TelemetrySink> ControlLoop<IO, S> {
    /// The shared state (clone the `Arc` for the supervisor / control service).
    pub fn shared(&self) -> &Arc<LoopShared> {
        &self.shared
    }
    /// Current state.
    pub fn state(&self) -> LoopState {
        self.state
    }
    /// Sub-phase of WaitingForRollers (meaningful only in that state).
    pub fn wait_phase(&self) -> WaitPhase {
        self.sequencer.phase()
    }
    /// The bring-up sequencer (calibration status).
    pub fn sequencer(&self) -> &DriveSequencer {
        &self.sequencer
    }
    /// Latched fault bits.
    pub fn fault_flags(&self) -> u64 {
        self.faults.latched
    }
    /// Cycles completed.
    pub fn cycle_count(&self) -> u64 {
        self.cycle
    }
    /// The sample published by the last cycle.
    pub fn last_sample(&self) -> &TelemetrySample {
        &self.sample
    }
    /// The inputs the last cycle read.
    pub fn feedback(&self) -> &Feedback {
        &self.feedback
    }
    /// The configuration.
    pub fn config(&self) -> &LoopConfig {
        &self.cfg
    }
    /// Loop period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }
    /// The model.
    pub fn model(&self) -> &AnyModel {
        self.haptics.model()
    }
    /// The model, mutably: fault injection in tests only (a loop whose model is
    /// changed behind its back is not the loop that was validated).
    #[doc(hidden)]
    pub fn model_mut_for_tests(&mut self) -> &mut AnyModel {
        self.haptics.model_mut()
    }
    /// The runtime inputs' hand-off (clone the `Arc` for the thread that receives them).
    pub fn inputs(&self) -> &Arc<RuntimeInputs> {
        self.world.inputs()
    }
    /// The configured world (level ground unless [`Self::set_world`] was called).
    pub fn world(&self) -> &World {
        self.world.world()
    }
    /// Sets the configured world; the model feels it from the next cycle (bumpless:
    /// only forces change).
    pub fn set_world(&mut self, world: World) {
        self.world.set_world(world);
    }
    /// The zero-moment offsets captured by the last calibration, N·m.
    pub fn moment_offsets_nm(&self) -> [f64; 2] {
        self.offsets_nm
    }
    /// The roller I/O.
    pub fn io(&self) -> &IO {
        &self.io
    }
    /// The roller I/O, mutably (tests inject through it).
    pub fn io_mut(&mut self) -> &mut IO {
        &mut self.io
    }
    /// The sink.
    pub fn sink(&self) -> &S {
        &self.sink
    }
    /// The sink, mutably.
    pub fn sink_mut(&mut self) -> &mut S {
        &mut self.sink
    }
    /// Takes the loop apart.
    pub fn into_parts(self) -> (IO, S, AnyModel) {
        (self.io, self.sink, *self.haptics.model())
    }

    /// The protocol armed for the next Start, or running.
    pub fn protocol(&self) -> &ProtocolRunner {
        &self.protocol
    }

    /// The live push metrics since the last Start (what the telemetry's push fields
    /// show, per stage too).
    pub fn push_metrics(&self) -> &ergo_metrics::Metrics {
        self.metrics.metrics()
    }

    /// Hands the runner's timing of this cycle to the loop (before [`Self::cycle`]).
    pub fn record_timing(&mut self, t: CycleTiming) {
        self.timing = t;
    }
}
