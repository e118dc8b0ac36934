//! The drives' side of the bus: status, heartbeat and fault-report frames sent, and
//! the host frames taken through the drives' intake gate.

use super::Ergometer;
use ergo_can_codec::{units, CanFrame, DriveHeartbeat, HostState, Message, RollerStatus, Side};
use ergo_drivers::CanTransport;

impl<T: CanTransport> Ergometer<T> {
    pub(super) fn rejected_u8(&self) -> u8 {
        self.counters().rx_rejected().min(255) as u8
    }

    pub(super) fn send_status(&mut self, side: Side) {
        let i = side.index();
        let sampled =
            self.rollers[i].sample_moment_nm(self.moment_extra_nm[i], self.moment_saturate[i]);
        let moment = match (self.stuck_pending[i], self.moment_stuck_at[i]) {
            (true, Some(frozen)) => frozen,
            (true, None) => *self.moment_stuck_at[i].insert(sampled),
            (false, _) => sampled,
        };
        let f = RollerStatus {
            side,
            encoder_count: self.rollers[i].encoder_count(),
            moment_raw: units::moment_to_raw_saturating(moment),
            state: self.drives[i].state(),
            alive: self.tx_alive_status[i].advance(),
        }
        .encode_unchecked();
        self.counters.tx_status += 1;
        self.queue_tx(f);
    }

    pub(super) fn send_heartbeat(&mut self, side: Side) {
        let i = side.index();
        let f = DriveHeartbeat {
            side,
            state: self.drives[i].state(),
            rx_rejected: self.rejected_u8(),
            alive: self.tx_alive_hb[i].advance(),
        }
        .encode_unchecked();
        self.counters.tx_heartbeats += 1;
        self.queue_tx(f);
    }

    pub(super) fn queue_tx(&mut self, frame: CanFrame) {
        let frame = if self.cfg.fd { frame.into_fd() } else { frame };
        if self.tx_pending.len() >= self.cfg.tx_queue_frames.max(1) {
            self.counters.tx_bus_overrun += 1;
            return;
        }
        let done = self.bus.schedule_tx(&frame, self.now_ns);
        self.tx_pending.push_back((done, frame));
    }

    pub(super) fn flush_tx(&mut self) {
        while self.tx_pending.front().is_some_and(|e| e.0 <= self.now_ns) {
            let (_, f) = self.tx_pending.pop_front().expect("front checked");
            if self.link.send(&f).is_err() {
                self.counters.tx_errors += 1;
            }
        }
        self.link.pump();
    }

    pub(super) fn handle_frame(&mut self, frame: &CanFrame) {
        self.counters.rx_frames += 1;
        self.bus.observe_rx(frame, self.now_ns);
        let now = self.now_ns;
        // One intake gate (decode, alive counter, direction); it counts rejections.
        let Ok(accepted) = self.gate.accept(frame) else {
            return;
        };
        match accepted.message {
            Message::VelocityCommand(c) => {
                self.counters.rx_commands += 1;
                for side in Side::BOTH {
                    let i = side.index();
                    if self.ignore_commands[i] {
                        self.drives[i].on_command_ignored(now);
                    } else {
                        self.drives[i].on_command(c.rad_s(side), now);
                    }
                }
            }
            Message::DriveControl(c) => {
                for side in Side::BOTH {
                    let v = self.rollers[side.index()].speed_rad_s();
                    self.drives[side.index()].on_control(c.bits(side), now, v);
                }
            }
            Message::DriveConfig(c) => {
                let mut applied = false;
                let mut refused = false;
                for side in Side::BOTH {
                    if c.applies_to(side) {
                        if self.drives[side.index()].on_config(&c) {
                            applied = true;
                        } else {
                            refused = true;
                        }
                    }
                }
                if applied {
                    self.counters.config_applied += 1;
                }
                if refused {
                    self.counters.config_refused += 1;
                }
            }
            Message::HostHeartbeat(h) => {
                for d in &mut self.drives {
                    d.on_host_heartbeat(h.state == HostState::Fault, now);
                }
            }
            // Drive → host messages never pass a drive gate.
            Message::RollerStatus(_) | Message::DriveHeartbeat(_) | Message::FaultReport(_) => {}
        }
    }
}
