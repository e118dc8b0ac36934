//! The cycle's telemetry sample, built from the parts and handed to the sink.

use ergo_model::ChairModel;
use ergo_telemetry::LoopState;

use super::ControlLoop;
use crate::io::RollerIo;
use crate::sink::TelemetrySink;

impl<IO: RollerIo, S: TelemetrySink> ControlLoop<IO, S> {
    // ------------------------------------------------------------------ telemetry

    pub(super) fn publish(&mut self) {
        let moments = self.user_moments_nm();
        let ms = *self.haptics.model().state();
        let c = self.io.counters();
        let s = &mut self.sample;
        s.state = self.state.code();
        s.cycle = self.cycle;
        s.time_ns = self.now_ns;
        s.fault_flags = self.faults.latched;
        s.moment_nm = moments;
        s.moment_offset_nm = self.offsets_nm;
        for i in 0..2 {
            let r = &self.feedback.rollers[i];
            s.wheel_angle_rad[i] = r.angle_rad;
            s.wheel_speed_rad_s[i] = r.speed_rad_s;
            s.drive_state[i] = r.drive.map_or(u32::MAX, |d| d as u32);
        }
        s.model_wheel_speed_rad_s = ms.wheel_speed;
        s.model_wheel_angle_rad = ms.wheel_angle;
        s.caster_angle_rad = ms.caster_angle;
        s.pose_x_m = ms.pose.x_m;
        s.pose_y_m = ms.pose.y_m;
        s.pose_phi_rad = ms.pose.phi_rad;
        s.command_rad_s = self.cmd_rad_s;
        s.wake_latency_ns = self.timing.wake_latency_ns;
        s.compute_ns = self.timing.prev_compute_ns;
        s.missed_deadlines = self.missed_deadlines;
        s.rx_frames = c.rx_frames;
        s.rx_decode_errors = c.rx_decode_errors;
        s.rx_counter_errors = c.rx_counter_errors;
        s.rx_invalid = c.rx_invalid;
        s.rx_stale = c.rx_stale;
        s.rx_foreign = c.rx_foreign;
        s.rx_overflow_dropped = c.rx_overflow_dropped;
        s.status_missing = self.status_missing;
        s.tx_frames = c.tx_frames;
        s.tx_errors = c.tx_errors;
        s.bus_events = c.bus_events;
        s.fault_count = self.faults.total;
        s.last_command_seq = self.last_command_seq;
        s.last_command_result = self.last_command_result.code();
        s.first_fault = self.faults.first;
        s.fault_counters = self.faults.counters;
        s.calibration_status = self.sequencer.calibration_status().code();
        let stage = self.protocol.fill_sample(s);
        // Pushes are counted whenever the calibrated moments mean something.
        let counting = matches!(
            self.state,
            LoopState::Ready | LoopState::Running | LoopState::SafeStop
        );
        let t_s = self.cycle as f64 * self.cfg.dt_s();
        self.metrics
            .cycle(counting, t_s, &self.feedback, moments, stage, s);
        self.world.publish(self.haptics.model(), s);
        self.sink.publish(&self.sample);
        self.shared.publish(
            self.cycle + 1,
            self.now_ns,
            self.state,
            self.faults.latched,
            self.faults.first,
            self.last_command_seq,
            self.last_command_result,
        );
    }
}
