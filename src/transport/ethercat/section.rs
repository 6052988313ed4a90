//! The testbed's `device.ethercat` section: which SubDevice drives each
//! actuated joint, its CiA 402 scaling and limits, where every other
//! sensor comes from, and how many lost cycles the bus may have in a row.
//! Read and checked here against the rest of the testbed; checked against
//! the bus itself by [`super::commission`].

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::limit_spec::Limits;
pub use super::scaling::Scaling;
use crate::config::testbed::Testbed;
use crate::device::{SensorFrame, ACTUATED};
use crate::error::{Error, Result};
use crate::names::{ACTUATED_JOINTS, CUFFS, INSOLE_COLUMNS, WRENCH_COLUMNS};

/// The section.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EthercatSection {
    /// The bus's network interface (`--device ethercat:IFACE` overrides it).
    pub interface: String,
    /// Cycles in a row whose working counter is wrong before the session
    /// takes the fault path (default 3).
    #[serde(default = "default_tolerance")]
    pub wkc_tolerance: u32,
    /// How long a frame may take to come back, ms (default 5). A lost
    /// frame holds its cycle up this long: on a real-time host with a
    /// dedicated NIC a real bus answers within tens of µs, so about two
    /// cycles is right there; an emulator on a loaded host needs more.
    #[serde(default = "default_frame_timeout")]
    pub frame_timeout_ms: f64,
    /// How long the bus may take from SAFE-OP to OP, with process data
    /// flowing, ms (default 10 000): real drives take tens to hundreds of
    /// ms, more with distributed clocks. Until every SubDevice is in OP
    /// the working counter is not judged.
    #[serde(default = "default_op_timeout")]
    pub op_timeout_ms: f64,
    /// How long after the arm every drive must be in operation enabled in
    /// cyclic synchronous torque (0x6061 = 10), ms (default 1 000); past
    /// it, the stop naming the drive that is not.
    #[serde(default = "default_enable_timeout")]
    pub enable_timeout_ms: f64,
    /// One drive per actuated joint, in any order.
    pub drives: Vec<DriveSpec>,
    /// Other sensors on the bus: PDO entries of SubDevices.
    #[serde(default)]
    pub sensors: Vec<SensorSpec>,
    /// Distributed clocks: SYNC0 on the SubDevices named (by default the
    /// drives) and on those whose ESI asks for it, and the cycle locked to
    /// the bus's system time.
    #[serde(default)]
    pub distributed_clocks: Option<DistributedClocks>,
    /// Every channel no drive or sensor gives, from a replay of a recorded
    /// session or a standardized trial (relative to the testbed's file),
    /// looped at its own rate.
    #[serde(default)]
    pub replay: Option<PathBuf>,
}

/// The distributed clocks' settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistributedClocks {
    /// When each cycle's frame goes out, µs after the SYNC0 pulse
    /// (default: half a cycle, so that the outputs wait half a cycle for
    /// the pulse that latches them).
    #[serde(default)]
    pub sync0_shift_us: Option<f64>,
    /// The SubDevices SYNC0 goes to (default: every drive's).
    #[serde(default)]
    pub sync0: Option<Vec<Locator>>,
    /// ESI files (relative to the testbed's): any SubDevice whose device
    /// description has a DC op mode that activates SYNC0 (AssignActivate
    /// 0x0300) gets it too.
    #[serde(default)]
    pub esi: Vec<PathBuf>,
    /// Frames of the static drift compensation sent at the start (default
    /// 1 000; ethercrab's own is 10 000): see the EtherCAT guide for what
    /// more of them bought, and cost.
    #[serde(default = "default_drift_frames")]
    pub drift_frames: u32,
}

fn default_drift_frames() -> u32 {
    1000
}

fn default_tolerance() -> u32 {
    3
}

fn default_frame_timeout() -> f64 {
    5.0
}

fn default_op_timeout() -> f64 {
    10_000.0
}

fn default_enable_timeout() -> f64 {
    1_000.0
}

fn one() -> f64 {
    1.0
}

/// Where a SubDevice is: its bus position (from 0), or its station alias.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Locator {
    /// Its position on the bus, from 0.
    #[serde(default)]
    pub position: Option<u16>,
    /// Its station alias (from its EEPROM), when positions may change.
    #[serde(default)]
    pub alias: Option<u16>,
}

/// A SubDevice's identity, as its ESI and the scan give it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Identity {
    /// Vendor id.
    #[serde(deserialize_with = "hex")]
    pub vendor: u32,
    /// Product code.
    #[serde(deserialize_with = "hex")]
    pub product: u32,
    /// Revision, when only one is allowed.
    #[serde(default, deserialize_with = "hex_opt")]
    pub revision: Option<u32>,
}

/// A CiA 402 drive of one actuated joint.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    /// The joint: `l_hip`, `l_knee`, `r_hip` or `r_knee`.
    pub joint: String,
    /// Which SubDevice it is.
    pub subdevice: Locator,
    /// What that SubDevice must be.
    pub identity: Identity,
    /// Position counts per motor revolution (0x6064, 0x606C per second).
    pub counts_per_rev: f64,
    /// Motor revolutions per joint revolution.
    pub gear_ratio: f64,
    /// The drive's rated torque 0x6076, mN.m at the motor: what the target
    /// torque 0x6071 and the actual torque 0x6077 are thousandths of.
    /// Read from the drive and compared.
    pub rated_torque_mnm: u32,
    /// +1, or −1 where the motor turns against the joint's flexion.
    #[serde(default = "one")]
    pub direction: f64,
    /// The position count at the joint's zero angle.
    #[serde(default)]
    pub zero_offset_counts: i64,
    /// The drive's own limits: every one its dictionary has, written
    /// before OP from the testbed, read back and compared, unless opted
    /// out by name.
    #[serde(default)]
    pub limits: Limits,
    /// The unit of its actual velocity 0x606C: position counts per second
    /// (the default), motor revolutions per minute (many drives' default),
    /// or a number: counts per second per unit. Checked against the
    /// drive's SI unit velocity 0x60A9 where its dictionary has it.
    #[serde(default)]
    pub velocity_unit: VelocityUnit,
}

/// The unit a drive reports its velocity 0x606C in.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum VelocityUnit {
    /// A named unit.
    Named(NamedVelocityUnit),
    /// Position counts per second per unit.
    Factor(f64),
}

/// The velocity units known by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NamedVelocityUnit {
    /// Position counts per second.
    #[default]
    CountsPerS,
    /// Motor revolutions per minute.
    Rpm,
}

impl Default for VelocityUnit {
    fn default() -> Self {
        VelocityUnit::Named(NamedVelocityUnit::CountsPerS)
    }
}

impl VelocityUnit {
    /// Position counts per second in one unit, for a motor of
    /// `counts_per_rev`.
    pub fn counts_per_s(self, counts_per_rev: f64) -> f64 {
        match self {
            VelocityUnit::Named(NamedVelocityUnit::CountsPerS) => 1.0,
            VelocityUnit::Named(NamedVelocityUnit::Rpm) => counts_per_rev / 60.0,
            VelocityUnit::Factor(f) => f,
        }
    }
}

/// A sensor that is a PDO entry of a SubDevice.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// The channel: `angle.l_ankle`, `velocity.r_ankle`, `fsr.l_heel`,
    /// `wrench.l_thigh.force_x`, …
    pub channel: String,
    /// The SubDevice that carries it.
    pub subdevice: Locator,
    /// What that SubDevice must be, unless it is one of the drives
    /// (whose identity is checked already).
    #[serde(default)]
    pub identity: Option<Identity>,
    /// The object, `0x2010:01`.
    pub object: String,
    /// Its type: `i8`, `u8`, `i16`, `u16`, `i32`, `u32` or `f32`.
    #[serde(rename = "type")]
    pub kind: Kind,
    /// SI value = raw × scale + offset.
    #[serde(default = "one")]
    pub scale: f64,
    /// See `scale`.
    #[serde(default)]
    pub offset: f64,
}

/// A PDO entry's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
#[allow(missing_docs)]
pub enum Kind {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
}

impl Kind {
    /// Its length in bits.
    pub fn bits(self) -> u8 {
        match self {
            Kind::I8 | Kind::U8 => 8,
            Kind::I16 | Kind::U16 => 16,
            Kind::I32 | Kind::U32 | Kind::F32 => 32,
        }
    }

    /// The value of `raw`'s low [`Kind::bits`] bits.
    pub fn value(self, raw: u32) -> f64 {
        match self {
            Kind::I8 => f64::from(raw as u8 as i8),
            Kind::U8 => f64::from(raw as u8),
            Kind::I16 => f64::from(raw as u16 as i16),
            Kind::U16 => f64::from(raw as u16),
            Kind::I32 => f64::from(raw as i32),
            Kind::U32 => f64::from(raw),
            Kind::F32 => f64::from(f32::from_bits(raw)),
        }
    }
}

/// A number as YAML writes it (`668`) or as an ESI does (`0x029c`, `#x029c`).
fn hex<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<u32, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum N {
        Int(u32),
        Text(String),
    }
    match N::deserialize(d)? {
        N::Int(n) => Ok(n),
        N::Text(s) => parse_hex(&s).ok_or_else(|| {
            serde::de::Error::custom(format!("`{s}` is not a number (0x029c or 668)"))
        }),
    }
}

fn hex_opt<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Option<u32>, D::Error> {
    hex(d).map(Some)
}

fn parse_hex(s: &str) -> Option<u32> {
    let s = s.trim();
    match s
        .strip_prefix("0x")
        .or_else(|| s.strip_prefix("0X"))
        .or_else(|| s.strip_prefix("#x"))
    {
        Some(h) => u32::from_str_radix(h, 16).ok(),
        None => s.parse().ok(),
    }
}

/// `0x2010:01` → (0x2010, 1).
pub fn parse_object(s: &str) -> Option<(u16, u8)> {
    let (i, sub) = s.split_once(':')?;
    let i = parse_hex(i).filter(|&i| i <= 0xFFFF)? as u16;
    let sub = u8::from_str_radix(sub.trim(), 16).ok()?;
    Some((i, sub))
}

/// Where a channel goes in a [`SensorFrame`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// A joint angle, rad (standardized joint order).
    Angle(usize),
    /// A joint velocity, rad/s.
    Velocity(usize),
    /// An FSR, N.
    Fsr(usize),
    /// A cuff's wrench component.
    Wrench(usize, usize),
}

/// Every slot a frame has, with its channel name.
pub fn slots() -> Vec<(String, Slot)> {
    let joints = ["l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"];
    let mut out = Vec::new();
    for (j, n) in joints.iter().enumerate() {
        out.push((format!("angle.{n}"), Slot::Angle(j)));
        out.push((format!("velocity.{n}"), Slot::Velocity(j)));
    }
    for (k, n) in INSOLE_COLUMNS.iter().enumerate() {
        out.push((format!("fsr.{n}"), Slot::Fsr(k)));
    }
    for (c, cuff) in CUFFS.iter().enumerate() {
        for (k, n) in WRENCH_COLUMNS.iter().enumerate() {
            out.push((format!("wrench.{cuff}.{n}"), Slot::Wrench(c, k)));
        }
    }
    out
}

impl Slot {
    /// Sets the slot's value in `f`.
    pub fn set(self, f: &mut SensorFrame, v: f64) {
        match self {
            Slot::Angle(j) => f.q[j] = v,
            Slot::Velocity(j) => f.qd[j] = v,
            Slot::Fsr(k) => f.fsr[k] = v,
            Slot::Wrench(c, k) => f.wrench[c][k] = v,
        }
    }

    /// The slot's value in `f`.
    pub fn get(self, f: &SensorFrame) -> f64 {
        match self {
            Slot::Angle(j) => f.q[j],
            Slot::Velocity(j) => f.qd[j],
            Slot::Fsr(k) => f.fsr[k],
            Slot::Wrench(c, k) => f.wrench[c][k],
        }
    }
}

/// The standardized joint index of actuated joint `k`.
pub const ACTUATED_INDEX: [usize; ACTUATED] = [0, 1, 3, 4];

/// The section, checked: its drives in actuated-joint order.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    /// The section as written.
    pub section: EthercatSection,
    /// `drives[k]` is actuated joint `k`'s (l_hip, l_knee, r_hip, r_knee).
    pub drives: [DriveSpec; ACTUATED],
    /// Each sensor's slot and object.
    pub sensors: Vec<(Slot, u16, u8)>,
    /// The replay's path, resolved against the testbed's folder.
    pub replay: Option<PathBuf>,
    /// The identities whose ESI asks for SYNC0 (from
    /// `distributed_clocks.esi`).
    pub sync0_identities: Vec<super::esi::EsiDevice>,
}

impl EthercatSection {
    /// The counts and times within their bounds; an error names the field.
    fn check_bounds(&self, origin: &std::path::Path) -> Result<()> {
        let bounds: [(&str, f64, f64, f64, &str); 4] = [
            (
                "wkc_tolerance",
                f64::from(self.wkc_tolerance),
                1.0,
                1000.0,
                "1 to 1000 cycles",
            ),
            (
                "frame_timeout_ms",
                self.frame_timeout_ms,
                0.1,
                1000.0,
                "0.1 to 1000 ms",
            ),
            (
                "op_timeout_ms",
                self.op_timeout_ms,
                1.0,
                600_000.0,
                "1 to 600 000 ms",
            ),
            (
                "enable_timeout_ms",
                self.enable_timeout_ms,
                1.0,
                60_000.0,
                "1 to 60 000 ms",
            ),
        ];
        for (name, v, lo, hi, says) in bounds {
            if !(lo..=hi).contains(&v) {
                return Err(Error::in_field(
                    origin,
                    format!("device.ethercat.{name}"),
                    format!("must be {says}"),
                ));
            }
        }
        Ok(())
    }
}
impl EthercatSection {
    /// The distributed clocks' settings checked, and the identities their
    /// ESI files say ask for SYNC0; errors name the field or the file.
    fn check_dc(&self, testbed: &Testbed) -> Result<Vec<super::esi::EsiDevice>> {
        let origin = &testbed.origin;
        let field = |f: String, m: String| Error::in_field(origin, f, m);
        let mut sync0_identities = Vec::new();
        if let Some(dc) = &self.distributed_clocks {
            let cycle_us = 1e6 / f64::from(testbed.rates.control_hz);
            if let Some(shift) = dc.sync0_shift_us {
                if !(shift.is_finite() && (0.0..cycle_us).contains(&shift)) {
                    return Err(field(
                        "device.ethercat.distributed_clocks.sync0_shift_us".into(),
                        format!("must be 0 to less than the cycle, {cycle_us} µs"),
                    ));
                }
            }
            if !(1..=100_000).contains(&dc.drift_frames) {
                return Err(field(
                    "device.ethercat.distributed_clocks.drift_frames".into(),
                    "must be 1 to 100 000".into(),
                ));
            }
            for (i, l) in dc.sync0.iter().flatten().enumerate() {
                locator(l).map_err(|m| {
                    field(format!("device.ethercat.distributed_clocks.sync0[{i}]"), m)
                })?;
            }
            for p in &dc.esi {
                sync0_identities.extend(super::esi::asking_for_sync0(&relative_to(origin, p))?);
            }
        }
        Ok(sync0_identities)
    }
}

impl EthercatSection {
    /// The testbed's section, checked against the rest of the testbed.
    pub fn of(testbed: &Testbed) -> Result<Checked> {
        let origin = &testbed.origin;
        let s: EthercatSection = testbed.device_section("ethercat")?.ok_or_else(|| {
            Error::in_field(origin, "device.ethercat", "no section for the EtherCAT bus")
        })?;
        let field = |f: String, m: String| Error::in_field(origin, f, m);
        if s.interface.is_empty() || s.interface.len() > 15 || s.interface.contains('/') {
            return Err(field(
                "device.ethercat.interface".into(),
                format!("`{}` is not a network interface's name", s.interface),
            ));
        }
        s.check_bounds(origin)?;
        let sync0_identities = s.check_dc(testbed)?;
        let mut drives: [Option<DriveSpec>; ACTUATED] = Default::default();
        for (i, d) in s.drives.iter().enumerate() {
            let at = |f: &str| format!("device.ethercat.drives[{i}].{f}");
            let Some(k) = ACTUATED_JOINTS.iter().position(|j| *j == d.joint) else {
                return Err(field(
                    at("joint"),
                    format!(
                        "`{}` is not an actuated joint ({})",
                        d.joint,
                        ACTUATED_JOINTS.join(", ")
                    ),
                ));
            };
            if drives[k].is_some() {
                return Err(field(at("joint"), format!("{} has two drives", d.joint)));
            }
            locator(&d.subdevice).map_err(|m| field(at("subdevice"), m))?;
            for (name, v) in [
                ("counts_per_rev", d.counts_per_rev),
                ("gear_ratio", d.gear_ratio),
                ("rated_torque_mnm", f64::from(d.rated_torque_mnm)),
                ("velocity_unit", d.velocity_unit.counts_per_s(1.0)),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(field(at(name), "must be a positive number".into()));
                }
            }
            if d.direction != 1.0 && d.direction != -1.0 {
                return Err(field(at("direction"), "must be 1 or -1".into()));
            }
            if d.limits
                .quick_stop_option
                .is_some_and(|q| !(0..=3).contains(&q))
            {
                // 5–8 stay in quick stop active with the power stage on.
                return Err(field(
                    at("limits.quick_stop_option"),
                    "must be 0 to 3: each ends in switch on disabled, with no torque".into(),
                ));
            }
            drives[k] = Some(d.clone());
        }
        let missing: Vec<&str> = (0..ACTUATED)
            .filter(|&k| drives[k].is_none())
            .map(|k| ACTUATED_JOINTS[k])
            .collect();
        if !missing.is_empty() {
            return Err(field(
                "device.ethercat.drives".into(),
                format!("no drive for {}", missing.join(", ")),
            ));
        }
        let drives = drives.map(|d| d.expect("checked"));
        let all = slots();
        let mut sensors = Vec::new();
        for (i, x) in s.sensors.iter().enumerate() {
            let at = |f: &str| format!("device.ethercat.sensors[{i}].{f}");
            let Some((_, slot)) = all.iter().find(|(n, _)| *n == x.channel) else {
                return Err(field(
                    at("channel"),
                    format!(
                        "`{}` is no channel (angle.l_ankle, fsr.l_heel, wrench.l_thigh.force_x, …)",
                        x.channel
                    ),
                ));
            };
            if drive_slot(*slot) {
                return Err(field(
                    at("channel"),
                    format!("{} comes from its joint's drive", x.channel),
                ));
            }
            if sensors.iter().any(|(s, _, _)| s == slot) {
                return Err(field(
                    at("channel"),
                    format!("{} is given twice", x.channel),
                ));
            }
            locator(&x.subdevice).map_err(|m| field(at("subdevice"), m))?;
            let (index, sub) = parse_object(&x.object).ok_or_else(|| {
                field(
                    at("object"),
                    format!("`{}` is not an object (0x2010:01)", x.object),
                )
            })?;
            if !(x.scale.is_finite() && x.offset.is_finite()) {
                return Err(field(at("scale"), "scale and offset must be finite".into()));
            }
            sensors.push((*slot, index, sub));
        }
        let replay = s.replay.as_ref().map(|p| relative_to(origin, p));
        if replay.is_none() {
            let missing: Vec<&str> = all
                .iter()
                .filter(|(_, slot)| {
                    !drive_slot(*slot) && !sensors.iter().any(|(s, _, _)| s == slot)
                })
                .map(|(n, _)| n.as_str())
                .collect();
            if !missing.is_empty() {
                return Err(field(
                    "device.ethercat".into(),
                    format!(
                        "no sensor gives {} ({} channels in all): map them to PDO entries under \
                         `sensors`, or give a `replay`",
                        missing[0],
                        missing.len()
                    ),
                ));
            }
        }
        Ok(Checked {
            section: s.clone(),
            drives,
            sensors,
            replay,
            sync0_identities,
        })
    }
}

/// Whether a drive gives `slot` (an actuated joint's angle or velocity).
impl Scaling {
    /// The drive's scaling.
    pub fn of(d: &DriveSpec) -> Scaling {
        let rad_per_count = d.direction * std::f64::consts::TAU / (d.counts_per_rev * d.gear_ratio);
        Scaling {
            rad_per_count,
            rad_s_per_unit: rad_per_count * d.velocity_unit.counts_per_s(d.counts_per_rev),
            zero: d.zero_offset_counts,
            nm_per_permille: d.direction * f64::from(d.rated_torque_mnm) * 1e-6 * d.gear_ratio,
        }
    }
}

impl Checked {
    /// The channels the replay fills, grouped (`fsr.* (8), angle.l_ankle,
    /// …`); `None` without a replay.
    pub fn replayed(&self) -> Option<String> {
        self.replay.as_ref()?;
        let names: Vec<String> = slots()
            .into_iter()
            .filter(|(_, slot)| {
                !drive_slot(*slot) && !self.sensors.iter().any(|(s, _, _)| s == slot)
            })
            .map(|(n, _)| n)
            .collect();
        let mut out: Vec<String> = Vec::new();
        let mut k = 0;
        while k < names.len() {
            let group = names[k].split('.').next().unwrap_or_default();
            let n = names[k..]
                .iter()
                .take_while(|x| x.split('.').next() == Some(group))
                .count();
            if n > 2 {
                out.push(format!("{group}.* ({n})"));
            } else {
                out.extend(names[k..k + n].iter().cloned());
            }
            k += n;
        }
        Some(out.join(", "))
    }
}

fn drive_slot(slot: Slot) -> bool {
    matches!(slot, Slot::Angle(j) | Slot::Velocity(j) if ACTUATED_INDEX.contains(&j))
}

fn locator(l: &Locator) -> std::result::Result<(), String> {
    match (l.position, l.alias) {
        (Some(_), None) | (None, Some(_)) => Ok(()),
        _ => Err("give one of `position` and `alias`".into()),
    }
}

/// `p` as the testbed at `origin` names it: relative to its folder.
fn relative_to(origin: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        return p.to_path_buf();
    }
    origin
        .parent()
        .map(|d| d.join(p))
        .unwrap_or_else(|| p.to_path_buf())
}
