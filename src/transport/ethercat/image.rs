//! The bus brought up, as the session's process image: its group in
//! SAFE-OP until the session asks for OP, then one exchange a cycle, on the
//! host's clock or on the distributed clocks' SYNC0.

use ethercrab::subdevice_group::{HasDc, NoDc, Op, SafeOp};
use ethercrab::DefaultLock;
use ethercrab::SubDeviceGroup;

use super::bus::{explain, Bus, MAX_SUBDEVICES, PDI_LEN};
use super::device::{CycleClock, Exchange, ProcessImage};

pub(super) type Group<S, DC = NoDc> = SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, DefaultLock, S, DC>;

/// Where the group is.
pub(super) enum Stage {
    SafeOp(Box<Group<SafeOp>>),
    Op(Box<Group<Op>>),
    SafeOpDc(Box<Group<SafeOp, HasDc>>),
    OpDc(Box<Group<Op, HasDc>>),
    Gone,
}

/// The bus brought up: its group in SAFE-OP until the session asks for OP.
pub struct BusImage {
    // Before `bus`: the group goes first (ethercrab's release needs it gone).
    pub(super) stage: Stage,
    pub(super) bus: Bus,
    pub(super) sizes: Vec<(usize, usize)>,
    pub(super) labels: Vec<String>,
    pub(super) expected: u16,
    pub(super) bring_ups: u64,
}

impl BusImage {
    /// The bus's TX/RX thread, on every cycle's path.
    pub fn threads(&self) -> Vec<std::os::unix::thread::RawPthread> {
        self.bus.io_thread().into_iter().collect()
    }
}

impl ProcessImage for BusImage {
    fn sizes(&self) -> &[(usize, usize)] {
        &self.sizes
    }

    fn bring_ups(&self) -> u64 {
        self.bring_ups
    }

    fn label(&self, k: usize) -> &str {
        self.labels.get(k).map_or("?", String::as_str)
    }

    fn expected_wkc(&self) -> u16 {
        self.expected
    }

    fn interface(&self) -> &str {
        self.bus.interface()
    }

    fn request_op(&mut self) -> std::result::Result<(), String> {
        self.stage = match std::mem::replace(&mut self.stage, Stage::Gone) {
            Stage::SafeOp(g) => Stage::Op(Box::new(
                self.bus
                    .run(|m| async move { g.request_into_op(m).await })
                    .map_err(|e| explain(&e))?,
            )),
            Stage::SafeOpDc(g) => Stage::OpDc(Box::new(
                self.bus
                    .run(|m| async move { g.request_into_op(m).await })
                    .map_err(|e| explain(&e))?,
            )),
            _ => return Err("the bus is not in SAFE-OP".into()),
        };
        Ok(())
    }

    fn exchange(
        &mut self,
        outputs: &[u8],
        inputs: &mut [u8],
    ) -> std::result::Result<Exchange, String> {
        if let Some(why) = self.bus.io_ended() {
            return Err(why);
        }
        let sizes = &self.sizes;
        let stage = &self.stage;
        self.bus.run(|m| async move {
            macro_rules! cycle {
                ($g:expr, $tx_rx:ident, $dc:expr) => {{
                    let g = $g;
                    let mut o = 0;
                    for (k, &(_, n)) in sizes.iter().enumerate() {
                        if n > 0 {
                            let sd = g.subdevice(m, k).map_err(|e| explain(&e))?;
                            sd.outputs_raw_mut().copy_from_slice(&outputs[o..o + n]);
                        }
                        o += n;
                    }
                    let r = g.$tx_rx(m).await.map_err(|e| explain(&e))?;
                    let mut i = 0;
                    let mut not_op = 0u64;
                    for (k, &(n, _)) in sizes.iter().enumerate() {
                        let sd = g.subdevice(m, k).map_err(|e| explain(&e))?;
                        if n > 0 {
                            inputs[i..i + n].copy_from_slice(&sd.inputs_raw()[..]);
                        }
                        i += n;
                        let state = r.subdevice_states.get(k).copied();
                        if k < 64 && state != Some(ethercrab::SubDeviceState::Op) {
                            not_op |= 1 << k;
                        }
                    }
                    Ok(Exchange {
                        wkc: r.working_counter,
                        not_op,
                        clock: $dc(&r.extra),
                    })
                }};
            }
            match stage {
                Stage::Op(g) => cycle!(g, tx_rx, free),
                // Before OP is asked for: inputs only, as SAFE-OP gives them.
                Stage::SafeOp(g) => cycle!(g, tx_rx, free),
                Stage::OpDc(g) => cycle!(g, tx_rx_dc, on_dc),
                Stage::SafeOpDc(g) => cycle!(g, tx_rx_dc, on_dc),
                Stage::Gone => Err("the bus is closed".into()),
            }
        })
    }

    fn al_status(&self, k: usize) -> String {
        let stage = &self.stage;
        let status = self.bus.run(|m| async move {
            macro_rules! status {
                ($g:expr) => {
                    $g.subdevice(m, k)?.status().await
                };
            }
            match stage {
                Stage::Op(g) => status!(g),
                Stage::SafeOp(g) => status!(g),
                Stage::OpDc(g) => status!(g),
                Stage::SafeOpDc(g) => status!(g),
                Stage::Gone => Err(ethercrab::error::Error::Internal),
            }
        });
        match status {
            Ok((state, code)) => format!("{state}, AL status {code}"),
            Err(e) => format!("its AL status cannot be read: {}", explain(&e)),
        }
    }

    fn leave_op(&mut self) {
        match std::mem::replace(&mut self.stage, Stage::Gone) {
            Stage::Op(g) => {
                let _ = self.bus.run(|m| async move {
                    let g = g.into_safe_op(m).await?;
                    let g = g.into_pre_op(m).await?;
                    g.into_init(m).await.map(|_| ())
                });
            }
            Stage::OpDc(g) => {
                let _ = self.bus.run(|m| async move {
                    let g = g.into_safe_op(m).await?;
                    let g = g.into_pre_op(m).await?;
                    g.into_init(m).await.map(|_| ())
                });
            }
            _ => {}
        }
    }
}

/// A cycle without distributed clocks: on the host's clock.
fn free(_: &()) -> Option<CycleClock> {
    None
}

/// A cycle on distributed clocks: when the next is due, and where this
/// one fell after SYNC0.
fn on_dc(c: &ethercrab::subdevice_group::CycleInfo) -> Option<CycleClock> {
    Some(CycleClock {
        next_cycle_in: c.next_cycle_wait.as_secs_f64(),
        after_sync0: c.cycle_start_offset.as_secs_f64(),
    })
}
