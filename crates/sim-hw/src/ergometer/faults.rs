//! Physical fault injection: what the fault script does to the rollers, the drives,
//! the sensors and the user at each substep (frame faults are in `crate::fault`).

use super::Ergometer;
use crate::fault::{FaultAction, FaultItem};
use ergo_can_codec::{FaultCode, FaultFlags, Side};
use ergo_drivers::CanTransport;

impl<T: CanTransport> Ergometer<T> {
    pub(super) fn apply_physical_faults(&mut self) {
        let now = self.now_ns;
        let mut frozen = false;
        let mut stuck = [false; 2];
        let mut sat = [false; 2];
        let mut extra = [0.0; 2];
        let mut stuck_moment = [false; 2];
        let mut ignore = [false; 2];
        let mut hands = [0.0; 2];
        for k in 0..self.faults.len() {
            let (item, started) = self.faults[k];
            let active = item.active(now);
            match item.action {
                FaultAction::Freeze if active => frozen = true,
                FaultAction::StuckEncoder(s) if active => {
                    for side in Side::BOTH {
                        stuck[side.index()] |= FaultItem::hits(s, side);
                    }
                }
                FaultAction::MomentSaturate(s) if active => {
                    for side in Side::BOTH {
                        sat[side.index()] |= FaultItem::hits(s, side);
                    }
                }
                FaultAction::MomentJump(s, nm) if active => {
                    for side in Side::BOTH {
                        if FaultItem::hits(s, side) {
                            extra[side.index()] += nm;
                        }
                    }
                }
                FaultAction::StuckMoment(s) if active => {
                    for side in Side::BOTH {
                        stuck_moment[side.index()] |= FaultItem::hits(s, side);
                    }
                }
                FaultAction::IgnoreCommands(s) if active => {
                    for side in Side::BOTH {
                        ignore[side.index()] |= FaultItem::hits(s, side);
                    }
                }
                FaultAction::HandsOn(s, nm) if active => {
                    for side in Side::BOTH {
                        if FaultItem::hits(s, side) {
                            hands[side.index()] += nm;
                        }
                    }
                }
                FaultAction::DriveFault(s) if active && !started => {
                    self.faults[k].1 = true;
                    for side in Side::BOTH {
                        if FaultItem::hits(s, side) {
                            let i = side.index();
                            let v = self.rollers[i].speed_rad_s();
                            self.drives[i].latch_fault(
                                FaultCode::OVERCURRENT,
                                FaultFlags::OVERCURRENT,
                                v,
                            );
                        }
                    }
                }
                _ => {}
            }
        }
        self.frozen = frozen;
        for (r, &st) in self.rollers.iter_mut().zip(stuck.iter()) {
            if r.encoder_stuck() != st {
                r.set_encoder_stuck(st);
            }
        }
        self.moment_saturate = sat;
        self.moment_extra_nm = extra;
        for (at, &stuck) in self.moment_stuck_at.iter_mut().zip(&stuck_moment) {
            if !stuck {
                *at = None;
            }
        }
        self.stuck_pending = stuck_moment;
        self.ignore_commands = ignore;
        self.hands_on_nm = hands;
    }
}
