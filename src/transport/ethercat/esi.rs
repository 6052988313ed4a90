//! What a SubDevice's ESI (EtherCAT Slave Information, the vendor's XML
//! description, ETG.2000) says of distributed clocks: which devices have a
//! DC op mode that activates SYNC0. A section that names ESI files gives
//! SYNC0 to every SubDevice on the bus such a file describes so.

use std::path::Path;

use crate::error::{Error, Place, Result};

/// One device description that asks for SYNC0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EsiDevice {
    /// Vendor id (`<Vendor><Id>`).
    pub vendor: u32,
    /// Product code (`<Type ProductCode>`).
    pub product: u32,
    /// Revision (`<Type RevisionNo>`), if the file gives one.
    pub revision: Option<u32>,
}

impl EsiDevice {
    /// Whether a SubDevice of this identity is this description's.
    pub fn describes(&self, vendor: u32, product: u32, revision: u32) -> bool {
        self.vendor == vendor
            && self.product == product
            && self.revision.is_none_or(|r| r == revision)
    }
}

/// AssignActivate's SYNC0 bits: the cyclic unit and SYNC0 activated.
const SYNC0_ACTIVE: u32 = 0x0300;

/// Every device in the ESI at `path` with a DC op mode whose
/// AssignActivate activates SYNC0; an error names the file, the line and
/// the element.
pub fn asking_for_sync0(path: &Path) -> Result<Vec<EsiDevice>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| {
        let p = e.pos();
        Error::content(
            path,
            Place::LineColumn(u64::from(p.row), u64::from(p.col)),
            "",
            format!("not an ESI (XML): {e}"),
        )
    })?;
    let at = |n: roxmltree::Node<'_, '_>, field: &str, m: String| {
        let line = doc.text_pos_at(n.range().start).row;
        Error::content(path, Place::Line(u64::from(line)), field, m)
    };
    let vendor_node = doc
        .descendants()
        .find(|n| n.has_tag_name("Vendor"))
        .and_then(|v| v.children().find(|c| c.has_tag_name("Id")))
        .ok_or_else(|| Error::in_field(path, "Vendor/Id", "no vendor id: not an ESI"))?;
    let vendor = number(vendor_node.text().unwrap_or_default())
        .ok_or_else(|| at(vendor_node, "Vendor/Id", "not a number".into()))?;
    let mut out = Vec::new();
    for device in doc.descendants().filter(|n| n.has_tag_name("Device")) {
        let Some(ty) = device.children().find(|c| c.has_tag_name("Type")) else {
            continue;
        };
        let product = ty
            .attribute("ProductCode")
            .and_then(number)
            .ok_or_else(|| {
                at(
                    ty,
                    "Device/Type@ProductCode",
                    "missing or not a number".into(),
                )
            })?;
        let revision = match ty.attribute("RevisionNo") {
            Some(r) => Some(
                number(r).ok_or_else(|| at(ty, "Device/Type@RevisionNo", "not a number".into()))?,
            ),
            None => None,
        };
        let mut asks = false;
        for a in device
            .descendants()
            .filter(|n| n.has_tag_name("AssignActivate"))
            .filter(|n| n.ancestors().any(|p| p.has_tag_name("Dc")))
        {
            let v = number(a.text().unwrap_or_default())
                .ok_or_else(|| at(a, "Dc/OpMode/AssignActivate", "not a number".into()))?;
            asks |= v & SYNC0_ACTIVE == SYNC0_ACTIVE;
        }
        if asks {
            out.push(EsiDevice {
                vendor,
                product,
                revision,
            });
        }
    }
    Ok(out)
}

/// A number as an ESI writes it: `#x029c`, `0x029c` or decimal.
fn number(s: &str) -> Option<u32> {
    let s = s.trim();
    match s.strip_prefix("#x").or_else(|| s.strip_prefix("0x")) {
        Some(h) => u32::from_str_radix(h, 16).ok(),
        None => s.parse().ok(),
    }
}
