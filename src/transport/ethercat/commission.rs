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
//!    (0x1C12, 0x1C13) and read back;
//! 4. the limits the testbed names written, read back and compared;
//! 5. a sensor on any other SubDevice found in its TxPDO map;
//! 6. SAFE-OP, and each SubDevice's process data sized as laid out.
//!
//! Any mismatch is an error naming the SubDevice and the object, and the
//! bus is left in PRE-OP (nothing moved). OP is asked for when the session
//! starts ([`super::device::ProcessImage::request_op`]).

use std::cell::Cell;
use std::time::Duration;

use ethercrab::std::ethercat_now;
use ethercrab::subdevice_group::{DcConfiguration, HasDc, NoDc, Op, SafeOp};
use ethercrab::{DcSync, DefaultLock, MainDevice, SubDeviceGroup, SubDeviceRef};

use super::bus::{self, bus_error, explain, Bus, SubDeviceInfo, MAX_SUBDEVICES, PDI_LEN};
use super::device::{
    CycleClock, DriveIo, Exchange, Layout, ProcessImage, SensorIo, DRIVE_INPUTS, DRIVE_OUTPUTS,
};
use super::section::{Checked, DriveSpec, Identity, Locator, Scaling};
use crate::config::testbed::Testbed;
use crate::device::ACTUATED;
use crate::error::Result;
use crate::names::ACTUATED_JOINTS;

type Group<S, DC = NoDc> = SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, DefaultLock, S, DC>;

/// Where the group is.
enum Stage {
    SafeOp(Box<Group<SafeOp>>),
    Op(Box<Group<Op>>),
    SafeOpDc(Box<Group<SafeOp, HasDc>>),
    OpDc(Box<Group<Op, HasDc>>),
    Gone,
}

/// Frames sent at the start to bring the distributed clocks together
/// (ethercrab's static drift compensation), when the bus uses them.
const DC_SYNC_FRAMES: u32 = 1000;
/// How long after configuring them the SYNC0 pulses start.
const SYNC0_START: Duration = Duration::from_millis(100);

/// The bus brought up: its group in SAFE-OP until the session asks for OP.
pub struct BusImage {
    // Before `bus`: the group goes first (ethercrab's release needs it gone).
    stage: Stage,
    bus: Bus,
    sizes: Vec<(usize, usize)>,
    labels: Vec<String>,
    expected: u16,
    bring_ups: u64,
}

/// The RxPDO map of a drive: controlword, modes of operation, target torque.
const RX_MAP: [u32; 3] = [0x6040_0010, 0x6060_0008, 0x6071_0010];
/// The TxPDO map of a drive before its sensors: statusword, position,
/// velocity, torque, error code.
const TX_MAP: [u32; 5] = [
    0x6041_0010,
    0x6064_0020,
    0x606C_0020,
    0x6077_0010,
    0x603F_0010,
];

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
) -> Result<(BusImage, Layout)> {
    let pdu = Duration::from_secs_f64(checked.section.frame_timeout_ms * 1e-3);
    let dc = checked.section.distributed_clocks.is_some();
    let mut attempt = 1;
    let (bus, up) = loop {
        let bus = Bus::open_with(interface, pdu, if dc { DC_SYNC_FRAMES } else { 0 })?;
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
    let (stage, layout, labels, sizes) = up.map_err(|e| match e {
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
    ))
}

type BroughtUp = (Stage, Layout, Vec<String>, Vec<(usize, usize)>);

async fn bring_up(
    main: &MainDevice<'static>,
    interface: &str,
    checked: &Checked,
    testbed: &Testbed,
    timed_out: &Cell<bool>,
) -> Result<BroughtUp> {
    // Every ethercrab error of the bring-up passes here: a timeout is
    // remembered, so that the caller may start over.
    let explain = |e: &ethercrab::error::Error| {
        if matches!(e, ethercrab::error::Error::Timeout(_)) {
            timed_out.set(true);
        }
        explain(e)
    };
    let mut group: Group<ethercrab::subdevice_group::PreOp> = main
        .init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)
        .await
        .map_err(|e| bus_error(interface, None, explain(&e)))?;
    let mut found: Vec<SubDeviceInfo> = Vec::new();
    for (position, sd) in group.iter(main).enumerate() {
        found.push(bus::describe(position, &sd).await);
    }
    let labels: Vec<String> = found.iter().map(SubDeviceInfo::label).collect();
    let err = |k: usize, m: String| bus_error(interface, Some(labels[k].clone()), m);

    // Drives: located, identified, each SubDevice at most one joint.
    let mut at = [0usize; ACTUATED];
    for (k, d) in checked.drives.iter().enumerate() {
        let what = format!("the {} drive (device.ethercat.drives)", d.joint);
        let p = locate(interface, &found, &d.subdevice, &what)?;
        identify(interface, &found[p], &d.identity, &what)?;
        if let Some(j) = at[..k].iter().position(|&q| q == p) {
            return Err(err(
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
    for (i, s) in checked.section.sensors.iter().enumerate() {
        let what = format!("sensor {} (device.ethercat.sensors[{i}])", s.channel);
        let p = locate(interface, &found, &s.subdevice, &what)?;
        match (&s.identity, at.contains(&p)) {
            (Some(id), _) => identify(interface, &found[p], id, &what)?,
            (None, true) => {}
            (None, false) => {
                return Err(err(
                    p,
                    format!("{what} is on a SubDevice that is no drive: give its `identity`"),
                ))
            }
        }
        sensor_at.push(p);
    }

    let mut drives = Vec::with_capacity(ACTUATED);
    let mut sensors = Vec::new();
    for (k, d) in checked.drives.iter().enumerate() {
        let p = at[k];
        let sd = group.subdevice(main, p).map_err(|e| err(p, explain(&e)))?;
        let fail = |m: String| err(p, format!("{} drive: {m}", d.joint));
        // The sensors this drive carries, mapped after its own entries.
        let mut extra = Vec::new();
        let mut bit = DRIVE_INPUTS * 8;
        for (i, s) in checked.section.sensors.iter().enumerate() {
            if sensor_at[i] != p {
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
        prepare_drive(&sd, d, &extra, testbed).await.map_err(fail)?;
        let scaling = Scaling::of(d);
        drives.push(DriveIo {
            subdevice: p,
            scaling,
            max_permille: host_max_permille(testbed, &scaling),
        });
    }
    // Sensors on other SubDevices: where their map has them.
    for (i, s) in checked.section.sensors.iter().enumerate() {
        let p = sensor_at[i];
        if at.contains(&p) {
            continue;
        }
        let (slot, index, sub) = checked.sensors[i];
        let info = &found[p];
        if let Some(e) = &info.pdo_error {
            return Err(err(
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
                return Err(err(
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
                return Err(err(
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

    let to = |what: &str, e: ethercrab::error::Error| {
        bus_error(interface, None, format!("{what}: {}", explain(&e)))
    };
    let mut sizes = Vec::new();
    let stage = match &checked.section.distributed_clocks {
        None => {
            let g = group
                .into_safe_op(main)
                .await
                .map_err(|e| to("to SAFE-OP", e))?;
            for sd in g.iter(main) {
                sizes.push((sd.inputs_raw().len(), sd.outputs_raw().len()));
            }
            Stage::SafeOp(Box::new(g))
        }
        Some(dc) => {
            // SYNC0 on every SubDevice that has distributed clocks.
            let mut with = 0;
            for mut sd in group.iter_mut(main) {
                if sd.dc_support().any() {
                    sd.set_dc_sync(DcSync::Sync0);
                    with += 1;
                }
            }
            if with == 0 {
                return Err(bus_error(
                    interface,
                    None,
                    "the testbed asks for distributed clocks, and no SubDevice has them".into(),
                ));
            }
            let cycle = 1.0 / f64::from(testbed.rates.control_hz);
            let shift = dc.sync0_shift_us.map_or(cycle / 2.0, |us| us * 1e-6);
            let g = group
                .into_pre_op_pdi(main)
                .await
                .map_err(|e| to("mapping the process data", e))?
                .configure_dc_sync(
                    main,
                    DcConfiguration {
                        start_delay: SYNC0_START,
                        sync0_period: Duration::from_secs_f64(cycle),
                        sync0_shift: Duration::from_secs_f64(shift),
                    },
                )
                .await
                .map_err(|e| to("configuring SYNC0", e))?
                .into_safe_op(main)
                .await
                .map_err(|e| to("to SAFE-OP", e))?;
            for sd in g.iter(main) {
                sizes.push((sd.inputs_raw().len(), sd.outputs_raw().len()));
            }
            Stage::SafeOpDc(Box::new(g))
        }
    };
    for (k, &p) in at.iter().enumerate() {
        let want_in = DRIVE_INPUTS
            + sensors
                .iter()
                .filter(|s| s.subdevice == p)
                .map(|s| usize::from(s.kind.bits()) / 8)
                .sum::<usize>();
        if sizes[p] != (want_in, DRIVE_OUTPUTS) {
            return Err(err(
                p,
                format!(
                    "{} drive: in SAFE-OP its process data is {} bytes in and {} out, not the {want_in} and {DRIVE_OUTPUTS} mapped",
                    ACTUATED_JOINTS[k], sizes[p].0, sizes[p].1
                ),
            ));
        }
    }
    let drives: [DriveIo; ACTUATED] = drives.try_into().expect("one per joint");
    Ok((
        stage,
        Layout {
            drives,
            sensors,
            wkc_tolerance: checked.section.wkc_tolerance,
        },
        labels,
        sizes,
    ))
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

/// The host's torque limit in thousandths of the drive's rated torque.
fn host_max_permille(testbed: &Testbed, s: &Scaling) -> i16 {
    (testbed.actuation.torque_limit_nm / s.nm_per_permille.abs())
        .round()
        .min(f64::from(i16::MAX)) as i16
}

/// One drive: its objects checked, its PDO map written, its limits set.
async fn prepare_drive<S>(
    sd: &SubDeviceRef<'_, S>,
    d: &DriveSpec,
    extra: &[u32],
    testbed: &Testbed,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    // Every object the map needs, present.
    for e in RX_MAP.iter().chain(&TX_MAP).chain(extra) {
        present(sd, (e >> 16) as u16, (e >> 8) as u8).await?;
    }
    let rated: u32 = bus::read(sd, 0x6076, 0).await?;
    if rated != d.rated_torque_mnm {
        return Err(format!(
            "0x6076:00 (motor rated torque) is {rated} mN.m, but the testbed says {} \
             (rated_torque_mnm): the torque's scaling would be wrong",
            d.rated_torque_mnm
        ));
    }
    // Supported drive modes, where the drive lists them: bit 9 is CST.
    if let Ok(modes) = sd.sdo_read::<u32>(0x6502, 0).await {
        if modes & (1 << 9) == 0 {
            return Err(format!(
                "0x6502:00 (supported drive modes) is {modes:#010x}: no cyclic synchronous torque"
            ));
        }
    }
    // The maps, unassigned while written, as CiA 301 wants.
    write(sd, 0x1C12, 0, 0u8).await?;
    write(sd, 0x1C13, 0, 0u8).await?;
    let tx: Vec<u32> = TX_MAP.iter().chain(extra).copied().collect();
    for (map, entries) in [(0x1600u16, &RX_MAP[..]), (0x1A00, &tx[..])] {
        write(sd, map, 0, 0u8).await?;
        for (j, e) in entries.iter().enumerate() {
            write(sd, map, j as u8 + 1, *e).await?;
        }
        write(sd, map, 0, entries.len() as u8).await?;
        for (j, e) in entries.iter().enumerate() {
            let back: u32 = bus::read(sd, map, j as u8 + 1).await?;
            if back != *e {
                return Err(format!(
                    "{map:#06x}:{:02x} reads back {back:#010x}, not the {e:#010x} written",
                    j + 1
                ));
            }
        }
    }
    write(sd, 0x1C12, 1, 0x1600u16).await?;
    write(sd, 0x1C12, 0, 1u8).await?;
    write(sd, 0x1C13, 1, 0x1A00u16).await?;
    write(sd, 0x1C13, 0, 1u8).await?;
    for (assign, map) in [(0x1C12u16, 0x1600u16), (0x1C13, 0x1A00)] {
        let n: u8 = bus::read(sd, assign, 0).await?;
        let m: u16 = bus::read(sd, assign, 1).await?;
        if (n, m) != (1, map) {
            return Err(format!(
                "{assign:#06x} reads back {n} PDOs starting {m:#06x}, not {map:#06x} alone"
            ));
        }
    }
    limits(sd, d, testbed).await
}

/// Whether object `index:sub` is in the drive's dictionary.
async fn present<S>(
    sd: &SubDeviceRef<'_, S>,
    index: u16,
    sub: u8,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    // Any length reads: the value is not wanted, only whether it is there.
    match sd.sdo_read::<u8>(index, sub).await {
        Ok(_) => Ok(()),
        Err(e) => Err(format!(
            "{index:#06x}:{sub:02x} ({}) is not in its dictionary, or not readable: {}",
            super::objects::label(index),
            explain(&e)
        )),
    }
}

/// Writes object `index:sub`; an error names it.
async fn write<T, S>(
    sd: &SubDeviceRef<'_, S>,
    index: u16,
    sub: u8,
    value: T,
) -> std::result::Result<(), String>
where
    T: ethercrab::EtherCrabWireWrite,
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    sd.sdo_write(index, sub, value).await.map_err(|e| {
        format!(
            "writing {index:#06x}:{sub:02x} ({}): {}",
            super::objects::label(index),
            explain(&e)
        )
    })
}

/// Writes `value`, reads it back and compares.
async fn set<T, S>(
    sd: &SubDeviceRef<'_, S>,
    index: u16,
    sub: u8,
    value: T,
) -> std::result::Result<(), String>
where
    T: ethercrab::EtherCrabWireWrite
        + ethercrab::EtherCrabWireReadSized
        + PartialEq
        + std::fmt::Debug
        + Copy,
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    write(sd, index, sub, value).await?;
    let back: T = bus::read(sd, index, sub).await?;
    if back != value {
        return Err(format!(
            "{index:#06x}:{sub:02x} ({}) reads back {back:?}, not the {value:?} written",
            super::objects::label(index)
        ));
    }
    Ok(())
}

/// The limits the testbed names for this drive, written and verified.
async fn limits<S>(
    sd: &SubDeviceRef<'_, S>,
    d: &DriveSpec,
    testbed: &Testbed,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let l = &d.limits;
    let s = Scaling::of(d);
    if l.max_torque {
        let permille = host_max_permille(testbed, &s).max(0) as u16;
        set(sd, 0x6072, 0, permille).await?;
    }
    if let Some(c) = l.max_current_permille {
        set(sd, 0x6073, 0, c).await?;
    }
    if let Some(v) = l.max_motor_speed {
        set(sd, 0x6080, 0, v).await?;
    }
    if l.software_position_limits {
        let j = joint_range(testbed, &d.joint);
        let (a, b) = (s.count(j.0), s.count(j.1));
        let (lo, hi) = (a.min(b), a.max(b));
        let fit = |c: i64| {
            i32::try_from(c).map_err(|_| {
                format!("the joint's range is {c} counts, past what 0x607D (i32) holds")
            })
        };
        set(sd, 0x607D, 1, fit(lo)?).await?;
        set(sd, 0x607D, 2, fit(hi)?).await?;
    }
    if let Some(q) = l.quick_stop_option {
        set(sd, 0x605A, 0, q).await?;
    }
    Ok(())
}

/// The joint's range in the testbed, rad.
fn joint_range(testbed: &Testbed, joint: &str) -> (f64, f64) {
    let k = ACTUATED_JOINTS
        .iter()
        .position(|j| *j == joint)
        .expect("checked by the section");
    testbed.joint_ranges_rad()[super::section::ACTUATED_INDEX[k]]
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
