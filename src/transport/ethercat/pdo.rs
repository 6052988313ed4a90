//! One drive made ready for cyclic synchronous torque, over CoE: every
//! object the maps need present, its rated torque as the testbed says, CST
//! among its modes, the RxPDO 0x1600 and TxPDO 0x1A00 written, assigned
//! and read back, its cycle (0x60C2, and with SYNC0 the sync mode
//! 0x1C32/0x1C33), then its limits ([`super::limits`]).

use ethercrab::SubDeviceRef;

use super::bus::{self, has, present, set, write};
use super::section::{DriveSpec, NamedVelocityUnit, VelocityUnit};
use crate::config::testbed::Testbed;

/// The RxPDO map of a drive: controlword, modes of operation, target torque.
pub(super) const RX_MAP: [u32; 3] = [0x6040_0010, 0x6060_0008, 0x6071_0010];
/// The TxPDO map of a drive before its sensors: statusword, position,
/// velocity, torque, error code, and the mode the drive runs (0x6061: its
/// word, not the one asked for).
pub(super) const TX_MAP: [u32; 6] = [
    0x6041_0010,
    0x6064_0020,
    0x606C_0020,
    0x6077_0010,
    0x603F_0010,
    0x6061_0008,
];

/// The bus's cycle as a drive is told it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Cycle {
    /// The cycle, s.
    pub period_s: f64,
    /// Whether this drive gets SYNC0.
    pub sync0: bool,
}

/// One drive: its objects checked, its PDO map written, its cycle told,
/// its limits set; the lines that say what its cycle and limits came to.
pub(super) async fn prepare_drive<S>(
    sd: &SubDeviceRef<'_, S>,
    d: &DriveSpec,
    extra: &[u32],
    testbed: &Testbed,
    cycle: Cycle,
) -> std::result::Result<Vec<String>, String>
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
    // The velocity's unit, where the drive says it.
    if let Ok(si) = sd.sdo_read::<u32>(0x60A9, 0).await {
        let rpm = VelocityUnit::Named(NamedVelocityUnit::Rpm);
        let declared_rpm = d.velocity_unit == rpm;
        if (si == 0x00B4_4700) != declared_rpm {
            return Err(format!(
                "0x60A9:00 (SI unit velocity) is {si:#010x}{}, but the testbed's \
                 velocity_unit is {:?}: the joint velocity would be scaled wrong",
                if si == 0x00B4_4700 { " (rpm)" } else { "" },
                d.velocity_unit
            ));
        }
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
    let told = tell_cycle(sd, cycle).await?;
    let limits = super::limits::limits(sd, d, testbed).await?;
    Ok(vec![format!("{} drive cycle: {told}", d.joint), limits])
}

/// The cycle written where the drive has the objects: the interpolation
/// period 0x60C2 (mantissa × 10^exponent s), and with SYNC0 the output and
/// input sync mode 0x1C32:01, 0x1C33:01 = 2 (DC SYNC0), as ETG.6010 asks of
/// a drive in a cyclic mode. What was written, for the session's line.
async fn tell_cycle<S>(
    sd: &SubDeviceRef<'_, S>,
    cycle: Cycle,
) -> std::result::Result<String, String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let mut said = Vec::new();
    if has(sd, 0x60C2, 1).await? && has(sd, 0x60C2, 2).await? {
        let (m, e) = mantissa_exponent(cycle.period_s).ok_or_else(|| {
            format!(
                "the cycle {} s is no mantissa 1–255 × 10^-9…0 s for 0x60C2",
                cycle.period_s
            )
        })?;
        set(sd, 0x60C2, 1, m).await?;
        set(sd, 0x60C2, 2, e).await?;
        said.push(format!("0x60C2 {m}×10^{e} s"));
    } else {
        said.push("0x60C2 not in its dictionary".to_owned());
    }
    if cycle.sync0 {
        for sm in [0x1C32u16, 0x1C33] {
            if has(sd, sm, 1).await? {
                set(sd, sm, 1, 2u16).await?;
                said.push(format!("{sm:#06X}:01 2 (DC SYNC0)"));
            }
        }
    }
    Ok(said.join(", "))
}

/// `s` as mantissa × 10^exponent, the mantissa 1–255, the exponent as
/// large as it can be (−9 to 0).
pub(super) fn mantissa_exponent(s: f64) -> Option<(u8, i8)> {
    (-9i8..=0).rev().find_map(|e| {
        let m = s / 10f64.powi(i32::from(e));
        let r = m.round();
        ((1.0..=255.0).contains(&r) && (m - r).abs() < 1e-6 * r).then_some((r as u8, e))
    })
}
