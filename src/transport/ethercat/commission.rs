//! Bringing a bus up for a session, as its testbed declares it, before any
//! process data moves a motor:
//!
//! 1. every SubDevice found and brought to PRE-OP;
//! 2. each drive and sensor SubDevice located (bus position or alias) and
//!    its identity compared with the testbed's;
//! 3. on each drive, over CoE: every object the CST map needs present, the
//!    rated torque 0x6076 as the testbed says, CST among its modes
//!    (0x6502, where it has it); the RxPDO 0x1600 (controlword, mode,
//!    target torque) and TxPDO 0x1A00 (statusword, position, velocity,
//!    torque, error code, then the sensors it carries) written, assigned
//!    (0x1C12, 0x1C13) and read back; its cycle told (0x60C2, and with
//!    SYNC0 0x1C32/0x1C33);
//! 4. its own limits, the lost-connection reaction and the SyncManager
//!    watchdog written from the testbed, read back and compared
//!    (`limits.rs`);
//! 5. a sensor on any other SubDevice found in its TxPDO map;
//! 6. SAFE-OP, through SYNC0's configuration for the SubDevices that get it
//!    (0x0981 read back), and each SubDevice's process data sized as laid
//!    out.
//!
//! Any mismatch is an error naming the SubDevice and the object, and the
//! bus is left in PRE-OP (nothing moved). OP is asked for when the session
//! starts ([`super::device::ProcessImage::request_op`]).
//!
//! The bus is then the session's process image ([`super::image`]); each
//! drive's maps are `pdo.rs`'s, its limits `limits.rs`'.

use std::cell::Cell;
use std::time::Duration;

use ethercrab::std::ethercat_now;
use ethercrab::subdevice_group::{DcConfiguration, PreOp};
use ethercrab::{DcSync, MainDevice};

use super::bus::{self, bus_error, explain, Bus, SubDeviceInfo, MAX_SUBDEVICES, PDI_LEN};
use super::device::{DriveIo, Layout, SensorIo, DRIVE_INPUTS, DRIVE_OUTPUTS};
use super::image::{BusImage, Group, Stage};
use super::limits::host_max_permille;
use super::pdo::{prepare_drive, Cycle};
use super::section::{Checked, Identity, Locator, Scaling};
use crate::config::testbed::Testbed;
use crate::device::ACTUATED;
use crate::error::{Error, Result};
use crate::names::ACTUATED_JOINTS;

/// How long after configuring them the SYNC0 pulses start.
const SYNC0_START: Duration = Duration::from_millis(100);

/// Bring-ups tried when frames went unanswered: commissioning sends
/// hundreds of frames with the cycle's short timeout, and on a loaded
/// host one may come back late; the bus is then closed and brought up
/// again from INIT. Nothing moves while commissioning (it ends in
/// SAFE-OP), so starting over is safe.
const BRING_UPS: usize = 3;

/// Brings up the bus at `interface` as `checked` (the testbed's section)
/// declares it.
pub fn commission(
    interface: &str,
    checked: &Checked,
    testbed: &Testbed,
) -> Result<(BusImage, Layout, Vec<String>)> {
    let pdu = Duration::from_secs_f64(checked.section.frame_timeout_ms * 1e-3);
    let drift_frames = checked
        .section
        .distributed_clocks
        .as_ref()
        .map_or(0, |dc| dc.drift_frames);
    let mut attempt = 1;
    let (bus, up) = loop {
        let bus = Bus::open_with(interface, pdu, drift_frames)?;
        let timed_out = Cell::new(false);
        let up = bus.run(|main| bring_up(main, interface, checked, testbed, &timed_out));
        match up {
            Err(e) if timed_out.get() && attempt < BRING_UPS => {
                // Counted in the link report (`bring-ups`), and named in
                // the error if the last one fails too.
                drop(e);
                bus.close();
                attempt += 1;
            }
            up => break (bus, up),
        }
    };
    let (stage, layout, labels, sizes, notes) = up.map_err(|e| match e {
        // The last of several: say that it was not the first.
        crate::error::Error::Bus {
            interface,
            subdevice,
            message,
        } if attempt > 1 => crate::error::Error::Bus {
            interface,
            subdevice,
            message: format!(
                "{message} (bring-up {attempt} of {BRING_UPS}; each earlier one had a frame unanswered too)"
            ),
        },
        e => e,
    })?;
    let expected = sizes
        .iter()
        .map(|&(i, o)| u16::from(i > 0) + 2 * u16::from(o > 0))
        .sum();
    Ok((
        BusImage {
            stage,
            bus,
            sizes,
            labels,
            expected,
            bring_ups: attempt as u64,
        },
        layout,
        notes,
    ))
}

/// The bus in SAFE-OP, its layout, each SubDevice's label, each one's
/// process data sizes, and the lines that say what each drive's limits
/// came to.
type BroughtUp = (Stage, Layout, Vec<String>, Vec<(usize, usize)>, Vec<String>);

/// What every stage of a bring-up needs: the bus's name, the testbed's
/// section checked, the testbed, and the flag a timeout sets (so that the
/// caller may start over).
struct Up<'a> {
    interface: &'a str,
    checked: &'a Checked,
    testbed: &'a Testbed,
    timed_out: &'a Cell<bool>,
}

/// Where each drive is (by bus position, in joint order), each sensor, and
/// which SubDevices get SYNC0.
struct Placed {
    drives: [usize; ACTUATED],
    sensors: Vec<usize>,
    sync0: Vec<usize>,
}

impl Up<'_> {
    /// Every ethercrab error of the bring-up passes here: a timeout is
    /// remembered.
    fn explain(&self, e: &ethercrab::error::Error) -> String {
        if matches!(e, ethercrab::error::Error::Timeout(_)) {
            self.timed_out.set(true);
        }
        explain(e)
    }

    /// An error naming SubDevice `k`.
    fn at(&self, labels: &[String], k: usize, m: String) -> Error {
        bus_error(self.interface, Some(labels[k].clone()), m)
    }

    /// An error naming the bus.
    fn bus(&self, what: &str, e: ethercrab::error::Error) -> Error {
        bus_error(
            self.interface,
            None,
            format!("{what}: {}", self.explain(&e)),
        )
    }
}

async fn bring_up(
    main: &MainDevice<'static>,
    interface: &str,
    checked: &Checked,
    testbed: &Testbed,
    timed_out: &Cell<bool>,
) -> Result<BroughtUp> {
    let up = Up {
        interface,
        checked,
        testbed,
        timed_out,
    };
    let (group, found) = scan(&up, main).await?;
    let labels: Vec<String> = found.iter().map(SubDeviceInfo::label).collect();
    let placed = place(&up, &found, &labels)?;
    let (drives, mut sensors, mut notes) =
        prepare_drives(&up, main, &group, &placed, &labels).await?;
    sensors_elsewhere(&up, &found, &placed, &labels, &mut sensors)?;
    let (stage, sizes) = to_safe_op(&up, main, group, &placed, &labels, &mut notes).await?;
    check_sizes(&up, &placed, &sensors, &sizes, &labels)?;
    let drives: [DriveIo; ACTUATED] = drives.try_into().expect("one per joint");
    Ok((
        stage,
        Layout {
            drives,
            sensors,
            wkc_tolerance: checked.section.wkc_tolerance,
            op_timeout_s: checked.section.op_timeout_ms / 1000.0,
            enable_timeout_s: checked.section.enable_timeout_ms / 1000.0,
        },
        labels,
        sizes,
        notes,
    ))
}

/// Stage 1: every SubDevice found, brought to PRE-OP and described.
async fn scan(
    up: &Up<'_>,
    main: &MainDevice<'static>,
) -> Result<(Group<PreOp>, Vec<SubDeviceInfo>)> {
    let group: Group<PreOp> = main
        .init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)
        .await
        .map_err(|e| bus_error(up.interface, None, up.explain(&e)))?;
    let mut found: Vec<SubDeviceInfo> = Vec::new();
    for (position, sd) in group.iter(main).enumerate() {
        found.push(bus::describe(position, &sd).await);
    }
    Ok((group, found))
}

/// Stage 2: each drive and sensor located and identified; each SubDevice
/// at most one joint's drive.
fn place(up: &Up<'_>, found: &[SubDeviceInfo], labels: &[String]) -> Result<Placed> {
    let interface = up.interface;
    let mut at = [0usize; ACTUATED];
    for (k, d) in up.checked.drives.iter().enumerate() {
        let what = format!("the {} drive (device.ethercat.drives)", d.joint);
        let p = locate(interface, found, &d.subdevice, &what)?;
        identify(interface, &found[p], &d.identity, &what)?;
        if let Some(j) = at[..k].iter().position(|&q| q == p) {
            return Err(up.at(
                labels,
                p,
                format!(
                    "is both the {} and the {} drive",
                    ACTUATED_JOINTS[j], d.joint
                ),
            ));
        }
        at[k] = p;
    }
    // Sensors: located; identified unless on a drive.
    let mut sensor_at = Vec::new();
    for (i, s) in up.checked.section.sensors.iter().enumerate() {
        let what = format!("sensor {} (device.ethercat.sensors[{i}])", s.channel);
        let p = locate(interface, found, &s.subdevice, &what)?;
        match (&s.identity, at.contains(&p)) {
            (Some(id), _) => identify(interface, &found[p], id, &what)?,
            (None, true) => {}
            (None, false) => {
                return Err(up.at(
                    labels,
                    p,
                    format!("{what} is on a SubDevice that is no drive: give its `identity`"),
                ))
            }
        }
        sensor_at.push(p);
    }
    let sync0 = sync0_at(up, found, &at)?;
    Ok(Placed {
        drives: at,
        sensors: sensor_at,
        sync0,
    })
}

/// The SubDevices SYNC0 goes to: those the section names (by default the
/// drives), and those an ESI it gives asks it for; none without
/// distributed clocks.
fn sync0_at(up: &Up<'_>, found: &[SubDeviceInfo], drives: &[usize]) -> Result<Vec<usize>> {
    let Some(dc) = &up.checked.section.distributed_clocks else {
        return Ok(Vec::new());
    };
    let mut at: Vec<usize> = match &dc.sync0 {
        Some(named) => named
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let what = format!("SubDevice {i} of device.ethercat.distributed_clocks.sync0");
                locate(up.interface, found, l, &what)
            })
            .collect::<Result<_>>()?,
        None => drives.to_vec(),
    };
    for d in found {
        let asks = up
            .checked
            .sync0_identities
            .iter()
            .any(|e| e.describes(d.vendor, d.product, d.revision));
        if asks {
            at.push(d.position);
        }
    }
    at.sort_unstable();
    at.dedup();
    Ok(at)
}

/// Stage 3: each drive prepared over CoE (objects, maps, limits), with the
/// sensors it carries mapped after its own entries.
async fn prepare_drives(
    up: &Up<'_>,
    main: &MainDevice<'static>,
    group: &Group<PreOp>,
    placed: &Placed,
    labels: &[String],
) -> Result<(Vec<DriveIo>, Vec<SensorIo>, Vec<String>)> {
    let checked = up.checked;
    let mut drives = Vec::with_capacity(ACTUATED);
    let mut notes = Vec::with_capacity(ACTUATED);
    let mut sensors = Vec::new();
    for (k, d) in checked.drives.iter().enumerate() {
        let p = placed.drives[k];
        let sd = group
            .subdevice(main, p)
            .map_err(|e| up.at(labels, p, up.explain(&e)))?;
        let fail = |m: String| up.at(labels, p, format!("{} drive: {m}", d.joint));
        let mut extra = Vec::new();
        let mut bit = DRIVE_INPUTS * 8;
        for (i, s) in checked.section.sensors.iter().enumerate() {
            if placed.sensors[i] != p {
                continue;
            }
            let (_, index, sub) = checked.sensors[i];
            extra.push((u32::from(index) << 16) | (u32::from(sub) << 8) | u32::from(s.kind.bits()));
            sensors.push(SensorIo {
                subdevice: p,
                bit,
                kind: s.kind,
                scale: s.scale,
                offset: s.offset,
                slot: checked.sensors[i].0,
            });
            bit += usize::from(s.kind.bits());
        }
        let cycle = Cycle {
            period_s: 1.0 / f64::from(up.testbed.rates.control_hz),
            sync0: placed.sync0.contains(&p),
        };
        notes.extend(
            prepare_drive(&sd, d, &extra, up.testbed, cycle)
                .await
                .map_err(fail)?,
        );
        let scaling = Scaling::of(d);
        drives.push(DriveIo {
            subdevice: p,
            scaling,
            max_permille: host_max_permille(up.testbed, &scaling),
        });
    }
    Ok((drives, sensors, notes))
}

/// Stage 4: each sensor on a SubDevice that is no drive found in the
/// TxPDO map it has.
fn sensors_elsewhere(
    up: &Up<'_>,
    found: &[SubDeviceInfo],
    placed: &Placed,
    labels: &[String],
    sensors: &mut Vec<SensorIo>,
) -> Result<()> {
    for (i, s) in up.checked.section.sensors.iter().enumerate() {
        let p = placed.sensors[i];
        if placed.drives.contains(&p) {
            continue;
        }
        let (slot, index, sub) = up.checked.sensors[i];
        let info = &found[p];
        if let Some(e) = &info.pdo_error {
            return Err(up.at(
                labels,
                p,
                format!(
                    "its PDO map cannot be read ({e}), so sensor {} cannot be found in it",
                    s.channel
                ),
            ));
        }
        let mut bit = 0usize;
        let mut hit = None;
        for e in info.tx_pdos.iter().flat_map(|x| &x.entries) {
            if e.index == index && e.sub == sub {
                hit = Some((bit, e.bits));
                break;
            }
            bit += usize::from(e.bits);
        }
        match hit {
            Some((b, bits)) if bits == s.kind.bits() => sensors.push(SensorIo {
                subdevice: p,
                bit: b,
                kind: s.kind,
                scale: s.scale,
                offset: s.offset,
                slot,
            }),
            Some((_, bits)) => {
                return Err(up.at(
                    labels,
                    p,
                    format!(
                        "{index:#06x}:{sub:02x} (sensor {}) is {bits} bits in its TxPDO map, not the {} of `{:?}`",
                        s.channel,
                        s.kind.bits(),
                        s.kind
                    ),
                ))
            }
            None => {
                return Err(up.at(
                    labels,
                    p,
                    format!(
                        "{index:#06x}:{sub:02x} (sensor {}) is in none of its TxPDOs ({}): \
                         `exobench ethercat scan` lists the entries it has",
                        s.channel,
                        info.tx_pdos
                            .iter()
                            .map(|x| format!("{:#06x}", x.index))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ))
            }
        }
    }
    Ok(())
}

/// Stage 5: SAFE-OP, through SYNC0's configuration where the testbed asks
/// for distributed clocks; each SubDevice's process data sizes. With
/// SYNC0, the line that says which SubDevices have it active (0x0981,
/// read back) is added to `notes`.
async fn to_safe_op(
    up: &Up<'_>,
    main: &MainDevice<'static>,
    mut group: Group<PreOp>,
    placed: &Placed,
    labels: &[String],
    notes: &mut Vec<String>,
) -> Result<(Stage, Vec<(usize, usize)>)> {
    let mut sizes = Vec::new();
    let stage = match &up.checked.section.distributed_clocks {
        None => {
            let g = group
                .into_safe_op(main)
                .await
                .map_err(|e| up.bus("to SAFE-OP", e))?;
            for sd in g.iter(main) {
                sizes.push((sd.inputs_raw().len(), sd.outputs_raw().len()));
            }
            Stage::SafeOp(Box::new(g))
        }
        Some(dc) => {
            for (p, mut sd) in group.iter_mut(main).enumerate() {
                if !placed.sync0.contains(&p) {
                    continue;
                }
                if !sd.dc_support().any() {
                    return Err(up.at(
                        labels,
                        p,
                        "is to get SYNC0, and has no distributed clocks".into(),
                    ));
                }
                sd.set_dc_sync(DcSync::Sync0);
            }
            let cycle = 1.0 / f64::from(up.testbed.rates.control_hz);
            let shift = dc.sync0_shift_us.map_or(cycle / 2.0, |us| us * 1e-6);
            let g = group
                .into_pre_op_pdi(main)
                .await
                .map_err(|e| up.bus("mapping the process data", e))?
                .configure_dc_sync(
                    main,
                    DcConfiguration {
                        start_delay: SYNC0_START,
                        sync0_period: Duration::from_secs_f64(cycle),
                        sync0_shift: Duration::from_secs_f64(shift),
                    },
                )
                .await
                .map_err(|e| up.bus("configuring SYNC0", e))?
                .into_safe_op(main)
                .await
                .map_err(|e| up.bus("to SAFE-OP", e))?;
            let (mut on, mut off) = (Vec::new(), Vec::new());
            for (p, sd) in g.iter(main).enumerate() {
                sizes.push((sd.inputs_raw().len(), sd.outputs_raw().len()));
                let active: u8 = sd
                    .register_read(ethercrab::RegisterAddress::DcSyncActive)
                    .await
                    .map_err(|e| up.at(labels, p, format!("reading 0x0981: {}", up.explain(&e))))?;
                if (active & 0x03 == 0x03) != placed.sync0.contains(&p) {
                    return Err(up.at(
                        labels,
                        p,
                        format!("0x0981 (DC activation) reads {active:#04x} after SYNC0's configuration"),
                    ));
                }
                if active & 0x03 == 0x03 {
                    &mut on
                } else {
                    &mut off
                }
                .push(labels[p].clone());
            }
            let mut line = format!("SYNC0 (0x0981 = 0x03) on {}", on.join(", "));
            if !off.is_empty() {
                line += &format!("; not on {}", off.join(", "));
            }
            notes.push(line);
            Stage::SafeOpDc(Box::new(g))
        }
    };
    Ok((stage, sizes))
}

/// Stage 6: each drive's process data in SAFE-OP as mapped.
fn check_sizes(
    up: &Up<'_>,
    placed: &Placed,
    sensors: &[SensorIo],
    sizes: &[(usize, usize)],
    labels: &[String],
) -> Result<()> {
    for (k, &p) in placed.drives.iter().enumerate() {
        let want_in = DRIVE_INPUTS
            + sensors
                .iter()
                .filter(|s| s.subdevice == p)
                .map(|s| usize::from(s.kind.bits()) / 8)
                .sum::<usize>();
        if sizes[p] != (want_in, DRIVE_OUTPUTS) {
            return Err(up.at(
                labels,
                p,
                format!(
                    "{} drive: in SAFE-OP its process data is {} bytes in and {} out, not the {want_in} and {DRIVE_OUTPUTS} mapped",
                    ACTUATED_JOINTS[k], sizes[p].0, sizes[p].1
                ),
            ));
        }
    }
    Ok(())
}

/// The position of the SubDevice `l` names.
fn locate(interface: &str, found: &[SubDeviceInfo], l: &Locator, what: &str) -> Result<usize> {
    let none = |m: String| bus_error(interface, None, m);
    match (l.position, l.alias) {
        (Some(p), _) => {
            let p = usize::from(p);
            if p < found.len() {
                Ok(p)
            } else {
                Err(none(format!(
                    "{what} is at position {p}, but the bus has {} SubDevices",
                    found.len()
                )))
            }
        }
        (None, Some(a)) => {
            let hits: Vec<usize> = found
                .iter()
                .filter(|d| d.alias == a)
                .map(|d| d.position)
                .collect();
            match hits[..] {
                [p] => Ok(p),
                [] => Err(none(format!(
                    "{what} has alias {a}, which no SubDevice has"
                ))),
                _ => Err(none(format!(
                    "{what} has alias {a}, which {} SubDevices have",
                    hits.len()
                ))),
            }
        }
        (None, None) => unreachable!("checked by the section"),
    }
}

/// Whether `d` is what the testbed says.
fn identify(interface: &str, d: &SubDeviceInfo, id: &Identity, what: &str) -> Result<()> {
    let rev_ok = id.revision.is_none_or(|r| r == d.revision);
    if d.vendor == id.vendor && d.product == id.product && rev_ok {
        return Ok(());
    }
    Err(bus_error(
        interface,
        Some(d.label()),
        format!(
            "is vendor {:#010x} product {:#010x} revision {:#010x}, but the testbed says {what} \
             is vendor {:#010x} product {:#010x}{}",
            d.vendor,
            d.product,
            d.revision,
            id.vendor,
            id.product,
            id.revision
                .map(|r| format!(" revision {r:#010x}"))
                .unwrap_or_default()
        ),
    ))
}
