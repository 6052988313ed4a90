//! An EtherCAT bus, with ethercrab as its MainDevice: the raw socket's
//! TX/RX loop on a thread of its own, and what a scan reads of each
//! SubDevice (identity, state, and over CoE its PDO assignment and maps).

use std::future::Future;
use std::thread::JoinHandle;
use std::time::Duration;

use ethercrab::std::ethercat_now;
use ethercrab::{MainDevice, MainDeviceConfig, PduRx, PduStorage, PduTx, Timeouts};

use super::objects;
use crate::error::{Error, Result};

/// SubDevices a bus may have (ethercrab wants a power of two).
pub const MAX_SUBDEVICES: usize = 64;
/// Bytes of process data of a whole bus, inputs and outputs.
pub const PDI_LEN: usize = 1024;
const MAX_FRAMES: usize = 16;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);

type IoResult = std::result::Result<(PduTx<'static>, PduRx<'static>), ethercrab::error::Error>;

/// An open bus: the MainDevice and its TX/RX thread, until [`Bus::close`].
pub struct Bus {
    interface: String,
    main: Option<MainDevice<'static>>,
    io: Option<JoinHandle<IoResult>>,
}

impl Bus {
    /// Opens the raw socket on `interface` (root, or `CAP_NET_RAW`) and
    /// starts its TX/RX loop, waiting ethercrab's default time for a frame.
    pub fn open(interface: &str) -> Result<Bus> {
        Self::open_with(interface, Timeouts::default().pdu, 0)
    }

    /// [`Bus::open`], waiting `pdu` for each frame to come back (a cyclic
    /// bus waits about two cycles, so that a lost frame costs little), and
    /// sending `dc_sync` frames at the start to bring the distributed
    /// clocks together (0: none, for a bus without them).
    pub fn open_with(interface: &str, pdu: Duration, dc_sync: u32) -> Result<Bus> {
        // One storage per bus, for the process's life: ethercrab's PDU
        // frames live in it and its handles borrow it for 'static. A
        // process opens a bus a few times at most (a scan, a session).
        let storage: &'static PduStorage<MAX_FRAMES, MAX_PDU_DATA> =
            Box::leak(Box::new(PduStorage::new()));
        let (tx, rx, pdu_loop) = storage
            .try_split()
            .map_err(|_| bus_error(interface, None, "the PDU storage is in use".into()))?;
        let task = ethercrab::std::tx_rx_task(interface, tx, rx).map_err(|e| {
            let why = match (e.kind(), e.raw_os_error()) {
                (_, Some(libc::ENODEV)) => "there is no such network interface".to_owned(),
                (std::io::ErrorKind::PermissionDenied, _) => {
                    "a raw socket needs root or CAP_NET_RAW".to_owned()
                }
                _ => format!("cannot open a raw socket on it: {e}"),
            };
            bus_error(interface, None, why)
        })?;
        let io = std::thread::Builder::new()
            .name("exobench-ethercat-io".into())
            .spawn(move || futures_lite::future::block_on(task))
            .map_err(|e| {
                bus_error(
                    interface,
                    None,
                    format!("cannot start its TX/RX thread: {e}"),
                )
            })?;
        let timeouts = Timeouts {
            pdu,
            state_transition: Duration::from_secs(2),
            wait_loop_delay: Duration::from_millis(2),
            mailbox_response: Duration::from_millis(1000),
            ..Timeouts::default()
        };
        let config = MainDeviceConfig {
            dc_static_sync_iterations: dc_sync,
            ..MainDeviceConfig::default()
        };
        Ok(Bus {
            interface: interface.to_owned(),
            main: Some(MainDevice::new(pdu_loop, timeouts, config)),
            io: Some(io),
        })
    }

    /// Why the TX/RX loop has ended, if it has (then no frame goes out
    /// again on this bus).
    pub fn io_ended(&mut self) -> Option<String> {
        if !self.io.as_ref().is_some_and(|h| h.is_finished()) {
            return None;
        }
        let why = match self.io.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => explain(&e),
            Some(Ok(Ok(_))) => "it was stopped".to_owned(),
            Some(Err(_)) | None => "it panicked".to_owned(),
        };
        Some(format!(
            "ethercrab's TX/RX loop has ended ({why}); a frame that comes back after \
             `frame_timeout_ms` can end it (ethercrab issue 293): give the bus a longer timeout"
        ))
    }

    /// The TX/RX loop's thread.
    pub fn io_thread(&self) -> Option<std::os::unix::thread::RawPthread> {
        use std::os::unix::thread::JoinHandleExt;
        self.io.as_ref().map(|h| h.as_pthread_t())
    }

    /// The interface.
    pub fn interface(&self) -> &str {
        &self.interface
    }

    /// Runs `f` on the MainDevice to completion. Groups it makes must not
    /// outlive it: [`Bus::close`] releases what they use.
    pub fn run<'a, F, Fut, T>(&'a self, f: F) -> T
    where
        F: FnOnce(&'a MainDevice<'static>) -> Fut,
        Fut: Future<Output = T>,
    {
        let main = self.main.as_ref().expect("open until closed");
        futures_lite::future::block_on(f(main))
    }

    /// Stops the TX/RX loop and waits for its thread.
    pub fn close(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        if let Some(main) = self.main.take() {
            // SAFETY: ethercrab requires every group made with this
            // MainDevice to be gone first: a scan's lives inside
            // `Bus::run`'s future, which has completed before `close` can
            // be called (it borrows the bus); a session's is a field of
            // `commission::BusImage` declared before its bus, so dropped
            // first.
            let _ = unsafe { main.release_all() };
        }
        if let Some(io) = self.io.take() {
            let _ = io.join();
        }
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        self.stop();
    }
}

/// An [`Error::Bus`].
pub fn bus_error(interface: &str, subdevice: Option<String>, message: String) -> Error {
    Error::Bus {
        interface: interface.to_owned(),
        subdevice,
        message,
    }
}

/// What ethercrab's error means to someone at the bus.
pub fn explain(e: &ethercrab::error::Error) -> String {
    match e {
        ethercrab::error::Error::Timeout(_) => {
            "no answer: is the cable in, the bus powered, the interface up?".into()
        }
        // ethercrab reads the mailbox only in answer to its own requests:
        // an emergency message reaches exobench as the answer to one.
        ethercrab::error::Error::Mailbox(ethercrab::error::MailboxError::Emergency {
            error_code,
            error_register,
        }) => format!(
            "the SubDevice sent an emergency message (EMCY): error code {error_code:#06x} ({}), \
             error register {error_register:#04x}",
            crate::device::drive_error_name(*error_code)
        ),
        other => other.to_string(),
    }
}

/// One SubDevice as a scan found it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SubDeviceInfo {
    /// Its position on the bus, from 0.
    pub position: usize,
    /// The configured station address the MainDevice gave it.
    pub address: u16,
    /// The station alias from its EEPROM (0: none).
    pub alias: u16,
    /// Vendor id.
    pub vendor: u32,
    /// Product code.
    pub product: u32,
    /// Revision number.
    pub revision: u32,
    /// Serial number.
    pub serial: u32,
    /// Its name, from its EEPROM.
    pub name: String,
    /// Its AL state when read (`PreOp` after a scan).
    pub state: String,
    /// Its RxPDOs (outputs), as assigned (0x1C12).
    pub rx_pdos: Vec<Pdo>,
    /// Its TxPDOs (inputs), as assigned (0x1C13).
    pub tx_pdos: Vec<Pdo>,
    /// Why its PDO map could not be read (no CoE mailbox, an abort).
    pub pdo_error: Option<String>,
    /// A CiA 402 drive's limits and rated torque (`None`: it has no
    /// statusword 0x6041, so is no drive).
    pub drive: Option<Vec<DriveObject>>,
}

/// One of a drive's limit objects as read: `value` is `None` when the
/// drive's dictionary lacks it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DriveObject {
    /// Its index.
    pub index: u16,
    /// Its subindex.
    pub sub: u8,
    /// Its standard name.
    pub name: &'static str,
    /// Its value.
    pub value: Option<i64>,
}

/// The limit objects a scan reads of a drive: index, subindex, signed,
/// bytes.
const DRIVE_OBJECTS: [(u16, u8, bool, u8); 10] = [
    (0x6076, 0, false, 4),
    (0x6072, 0, false, 2),
    (0x60E0, 0, false, 2),
    (0x60E1, 0, false, 2),
    (0x6073, 0, false, 2),
    (0x6080, 0, false, 4),
    (0x607D, 1, true, 4),
    (0x607D, 2, true, 4),
    (0x605A, 0, true, 2),
    (0x6007, 0, true, 2),
];

impl SubDeviceInfo {
    /// How errors name it: `#1 0x1001 EVS-NET-01`.
    pub fn label(&self) -> String {
        format!("#{} {:#06x} {}", self.position, self.address, self.name)
    }
}

/// One PDO: its mapping object and the entries it maps, in order.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Pdo {
    /// The mapping object (0x1600…, 0x1A00…).
    pub index: u16,
    /// Its entries.
    pub entries: Vec<PdoEntry>,
}

/// One entry of a PDO map.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PdoEntry {
    /// The object's index.
    pub index: u16,
    /// Its subindex.
    pub sub: u8,
    /// Its length in bits.
    pub bits: u8,
}

impl PdoEntry {
    /// The object's standard name, if it is one ([`objects::name`]).
    pub fn name(&self) -> &'static str {
        objects::name(self.index).unwrap_or(if self.index == 0 {
            "padding"
        } else {
            "(vendor object)"
        })
    }
}

/// Every SubDevice on the bus at `interface`, in bus order, brought to
/// PRE-OP (nothing is written that moves a motor: no PDO is exchanged).
pub fn scan(interface: &str) -> Result<Vec<SubDeviceInfo>> {
    let bus = Bus::open(interface)?;
    let found = bus.run(|main| async move {
        let group = main
            .init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)
            .await
            .map_err(|e| bus_error(interface, None, explain(&e)))?;
        let mut found = Vec::new();
        for (position, sd) in group.iter(main).enumerate() {
            found.push(describe(position, &sd).await);
        }
        Ok::<_, Error>(found)
    });
    bus.close();
    found
}

/// What a SubDevice at `position` says of itself: identity, state, and its
/// PDO map over CoE.
pub async fn describe<S>(position: usize, sd: &ethercrab::SubDeviceRef<'_, S>) -> SubDeviceInfo
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let id = sd.identity();
    let state = match sd.status().await {
        Ok((s, _)) => format!("{s:?}"),
        Err(e) => format!("unknown ({})", explain(&e)),
    };
    let mut info = SubDeviceInfo {
        position,
        address: sd.configured_address(),
        alias: sd.alias_address(),
        vendor: id.vendor_id,
        product: id.product_id,
        revision: id.revision,
        serial: id.serial,
        name: sd.name().to_owned(),
        state,
        rx_pdos: Vec::new(),
        tx_pdos: Vec::new(),
        pdo_error: None,
        drive: None,
    };
    match (assigned(sd, 0x1C12).await, assigned(sd, 0x1C13).await) {
        (Ok(rx), Ok(tx)) => (info.rx_pdos, info.tx_pdos) = (rx, tx),
        (Err(e), _) | (_, Err(e)) => info.pdo_error = Some(e),
    }
    if info.pdo_error.is_none() && sd.sdo_read::<u16>(0x6041, 0).await.is_ok() {
        let mut objects = Vec::new();
        for (index, sub, signed, bytes) in DRIVE_OBJECTS {
            let value = match (signed, bytes) {
                (false, 2) => sd.sdo_read::<u16>(index, sub).await.map(i64::from),
                (false, _) => sd.sdo_read::<u32>(index, sub).await.map(i64::from),
                (true, 2) => sd.sdo_read::<i16>(index, sub).await.map(i64::from),
                (true, _) => sd.sdo_read::<i32>(index, sub).await.map(i64::from),
            };
            objects.push(DriveObject {
                index,
                sub,
                name: objects::name(index).unwrap_or("?"),
                value: value.ok(),
            });
        }
        info.drive = Some(objects);
    }
    info
}

/// The PDOs assigned in `assign` (0x1C12 or 0x1C13) and their maps, read
/// over CoE; an error names the object that failed.
async fn assigned<S>(
    sd: &ethercrab::SubDeviceRef<'_, S>,
    assign: u16,
) -> std::result::Result<Vec<Pdo>, String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let n: u8 = read(sd, assign, 0).await?;
    let mut pdos = Vec::new();
    for k in 1..=n {
        let index: u16 = read(sd, assign, k).await?;
        let m: u8 = read(sd, index, 0).await?;
        let mut entries = Vec::new();
        for j in 1..=m {
            let e: u32 = read(sd, index, j).await?;
            entries.push(PdoEntry {
                index: (e >> 16) as u16,
                sub: (e >> 8) as u8,
                bits: e as u8,
            });
        }
        pdos.push(Pdo { index, entries });
    }
    Ok(pdos)
}

/// Object `index:sub` read over CoE; an error names the object.
pub async fn read<T, S>(
    sd: &ethercrab::SubDeviceRef<'_, S>,
    index: u16,
    sub: u8,
) -> std::result::Result<T, String>
where
    T: ethercrab::EtherCrabWireReadSized,
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    sd.sdo_read(index, sub)
        .await
        .map_err(|e| format!("{index:#06x}:{sub:02x}: {}", explain(&e)))
}

/// A scan as text, one SubDevice after another.
pub fn render(found: &[SubDeviceInfo]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "{} SubDevices", found.len());
    for d in found {
        let _ = writeln!(
            s,
            "#{} {:#06x} {}: vendor {:#010x} product {:#010x} revision {:#010x} serial {} alias {} state {}",
            d.position, d.address, d.name, d.vendor, d.product, d.revision, d.serial, d.alias, d.state
        );
        for (what, pdos) in [("RxPDO", &d.rx_pdos), ("TxPDO", &d.tx_pdos)] {
            for p in pdos {
                let _ = writeln!(s, "  {what} {:#06x}", p.index);
                for e in &p.entries {
                    let _ = writeln!(
                        s,
                        "    {:#06x}:{:02x} {:>2} bit  {}",
                        e.index,
                        e.sub,
                        e.bits,
                        e.name()
                    );
                }
            }
        }
        if let Some(e) = &d.pdo_error {
            let _ = writeln!(s, "  PDO map not readable: {e}");
        }
        for o in d.drive.iter().flatten() {
            let v = o
                .value
                .map_or_else(|| "not in its dictionary".to_owned(), |v| v.to_string());
            let _ = writeln!(s, "  {:#06x}:{:02x} {} = {v}", o.index, o.sub, o.name);
        }
    }
    s
}

/// Object `index:sub` in the drive's dictionary ([`has`]); an error
/// names it.
pub async fn present<S>(
    sd: &ethercrab::SubDeviceRef<'_, S>,
    index: u16,
    sub: u8,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    if has(sd, index, sub).await? {
        Ok(())
    } else {
        Err(format!(
            "{index:#06x}:{sub:02x} ({}) is not in its dictionary",
            super::objects::label(index)
        ))
    }
}

/// A value an object can be set to and read back as ([`set`]).
pub trait Setting:
    ethercrab::EtherCrabWireWrite
    + ethercrab::EtherCrabWireReadSized
    + PartialEq
    + std::fmt::Debug
    + Copy
{
}

impl<T> Setting for T where
    T: ethercrab::EtherCrabWireWrite
        + ethercrab::EtherCrabWireReadSized
        + PartialEq
        + std::fmt::Debug
        + Copy
{
}

/// Writes object `index:sub`; an error names it.
pub async fn write<T, S>(
    sd: &ethercrab::SubDeviceRef<'_, S>,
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
pub async fn set<T: Setting, S>(
    sd: &ethercrab::SubDeviceRef<'_, S>,
    index: u16,
    sub: u8,
    value: T,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    write(sd, index, sub, value).await?;
    let back: T = read(sd, index, sub).await?;
    if back != value {
        return Err(format!(
            "{index:#06x}:{sub:02x} ({}) reads back {back:?}, not the {value:?} written",
            super::objects::label(index)
        ));
    }
    Ok(())
}

/// Whether object `index:sub` is in the drive's dictionary: `false` only
/// on the drive's own word (SDO abort "object does not exist" or
/// "subindex does not exist"); any other failure is an error.
pub async fn has<S>(
    sd: &ethercrab::SubDeviceRef<'_, S>,
    index: u16,
    sub: u8,
) -> std::result::Result<bool, String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    use ethercrab::error::{CoeAbortCode as A, Error as E, MailboxError};
    match sd.sdo_read::<u8>(index, sub).await {
        Ok(_) => Ok(true),
        Err(E::Mailbox(MailboxError::Aborted {
            code: A::NotFound | A::SubIndexNotFound,
            ..
        })) => Ok(false),
        Err(e) => Err(format!(
            "{index:#06x}:{sub:02x} ({}): {}",
            super::objects::label(index),
            explain(&e)
        )),
    }
}
