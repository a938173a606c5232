//! The slot plan of the row parser: which columns of a delimited file are converted, how, and
//! what they mean.
//!
//! Slots come in a fixed order: time, the three magnetometer components, the attitude columns of
//! the convention (α β γ, roll pitch yaw, or qw qx qy qz), the reference field (NED or ENU), the
//! position, UTC, the day columns and the regressors. A missing value (`*`) in a required slot
//! (time, UTC, position, day) drops the row; elsewhere it leaves NaN there.

use super::rows::{RowSpec, SlotKind};
use super::Dialect;
use super::Layout;
use crate::error::{Error, Result};
use crate::log::mapping::{self, Role};
use crate::log::Convention;

/// The slots of one layout.
pub(crate) struct Plan {
    pub convention: Convention,
    /// The attitude roles of the convention, in slot order.
    pub attitude_roles: Vec<Role>,
    /// Per slot: its role, its column and how its cell is converted.
    pub slots: Vec<(Role, usize, SlotKind)>,
    /// Per column: its slot, or `usize::MAX` for a column that is not converted.
    pub col_slot: Vec<usize>,
    pub kinds: Vec<SlotKind>,
    /// Per slot, for messages: `mag_x_nt = mag_x`.
    pub slot_names: Vec<String>,
    /// Bit `s` is set when a missing value in slot `s` drops the row.
    pub required: u64,
    /// Whether the reference field comes as NED (`ref_n, ref_e, ref_d`) or ENU columns.
    pub ref_ned: bool,
    pub ref_enu: bool,
    /// Whether latitude and longitude are mapped.
    pub has_pos: bool,
}

impl Plan {
    /// The plan of a layout; an error names the role that has no column and how to map it.
    pub fn new(layout: &Layout, file_name: &str) -> Result<Plan> {
        let m = &layout.mapping;
        let names = mapping::list_names(&layout.columns);
        // Required roles.
        for (role, flag) in [
            (Role::MagX, "mag_x"),
            (Role::MagY, "mag_y"),
            (Role::MagZ, "mag_z"),
        ] {
            if m.column(role).is_none() {
                return Err(Error::invalid(format!(
                    "{file_name}: no column looks like magnetometer {}; columns are: {names}; map one \
                     with --map {flag}=NAME",
                    &flag[4..].to_uppercase()
                )));
            }
        }
        let convention = m.convention.ok_or_else(|| {
            Error::invalid(format!(
                "{file_name}: no attitude columns were found (looked for roll/pitch/yaw or heading, \
                 alpha/beta/gamma, qw/qx/qy/qz or q0..q3); columns are: {names}; map them with --map \
                 roll=NAME --map pitch=NAME --map yaw=NAME (or alpha/beta/gamma, qw/qx/qy/qz)"
            ))
        })?;
        let attitude_roles: Vec<Role> = match convention {
            Convention::Paper => vec![Role::Alpha, Role::Beta, Role::Gamma],
            Convention::Aerospace => vec![Role::Roll, Role::Pitch, Role::Yaw],
            Convention::Quaternion => vec![Role::Qw, Role::Qx, Role::Qy, Role::Qz],
        };
        for r in &attitude_roles {
            if m.column(*r).is_none() {
                return Err(Error::invalid(format!(
                    "{file_name}: the {} convention needs a column for {}, and none was found; \
                     columns are: {names}; map it with --map {}=NAME",
                    format!("{convention:?}").to_lowercase(),
                    r.name(),
                    r.name()
                )));
            }
        }
        // Slots in a fixed order.
        let mut slots: Vec<(Role, usize, SlotKind)> = Vec::new();
        let time_kind = m
            .get(Role::Time)
            .map(|a| &layout.columns[a.column])
            .map(|c| {
                if c.numeric_share >= 0.5 {
                    SlotKind::Number
                } else if c.clock_share >= 0.5 {
                    SlotKind::Clock
                } else {
                    SlotKind::IsoTime
                }
            })
            .unwrap_or(SlotKind::Number);
        let mut add = |role: Role, kind: SlotKind| {
            if let Some(c) = m.column(role) {
                slots.push((role, c, kind));
            }
        };
        add(Role::Time, time_kind);
        for r in [Role::MagX, Role::MagY, Role::MagZ] {
            add(r, SlotKind::Number);
        }
        for r in &attitude_roles {
            add(*r, SlotKind::Number);
        }
        let ref_ned = [Role::RefN, Role::RefE, Role::RefD]
            .iter()
            .all(|r| m.column(*r).is_some());
        let ref_enu = [Role::RefE, Role::RefN, Role::RefU]
            .iter()
            .all(|r| m.column(*r).is_some());
        if ref_ned {
            for r in [Role::RefN, Role::RefE, Role::RefD] {
                add(r, SlotKind::Number);
            }
        } else if ref_enu {
            for r in [Role::RefE, Role::RefN, Role::RefU] {
                add(r, SlotKind::Number);
            }
        }
        let has_pos = m.column(Role::Lat).is_some() && m.column(Role::Lon).is_some();
        if has_pos {
            add(Role::Lat, SlotKind::Number);
            add(Role::Lon, SlotKind::Number);
            add(Role::Height, SlotKind::Number);
        }
        if let Some(a) = m.get(Role::TimeUtc) {
            let iso = layout.columns[a.column].numeric_share < 0.5;
            add(
                Role::TimeUtc,
                if iso {
                    SlotKind::IsoTime
                } else {
                    SlotKind::Number
                },
            );
        }
        // The calendar day of each row: YEAR + DOY, or a DATE column.
        let day_roles = if m.column(Role::Year).is_some() && m.column(Role::Doy).is_some() {
            vec![Role::Year, Role::Doy]
        } else if m.column(Role::Date).is_some() {
            vec![Role::Date]
        } else {
            Vec::new()
        };
        if !day_roles.is_empty()
            && m.column(Role::TimeUtc).is_none()
            && time_kind != SlotKind::IsoTime
        {
            if day_roles[0] == Role::Date {
                add(Role::Date, SlotKind::Date);
            } else {
                add(Role::Year, SlotKind::Number);
                add(Role::Doy, SlotKind::Number);
            }
        }
        add(Role::Current, SlotKind::Number);
        add(Role::Throttle, SlotKind::Number);

        let mut col_slot = vec![usize::MAX; layout.columns.len()];
        for (s, (_, c, _)) in slots.iter().enumerate() {
            col_slot[*c] = s;
        }
        let kinds: Vec<SlotKind> = slots.iter().map(|s| s.2).collect();
        let slot_names: Vec<String> = slots
            .iter()
            .map(|(r, c, _)| format!("{} = {}", layout.columns[*c].name, r.name()))
            .collect();
        // A missing value (`*`) in these drops the row; elsewhere it becomes NaN.
        let required: u64 = slots
            .iter()
            .enumerate()
            .filter(|(_, (r, _, _))| {
                matches!(
                    r,
                    Role::Time
                        | Role::TimeUtc
                        | Role::Lat
                        | Role::Lon
                        | Role::Height
                        | Role::Year
                        | Role::Doy
                        | Role::Date
                )
            })
            .fold(0, |acc, (s, _)| acc | (1u64 << s));
        Ok(Plan {
            convention,
            attitude_roles,
            slots,
            col_slot,
            kinds,
            slot_names,
            required,
            ref_ned,
            ref_enu,
            has_pos,
        })
    }

    /// The slot of a role, if it is mapped.
    pub fn slot(&self, role: Role) -> Option<usize> {
        self.slots.iter().position(|s| s.0 == role)
    }

    /// What the row parser needs of this plan.
    pub fn row_spec<'a>(&'a self, dialect: &'a Dialect) -> RowSpec<'a> {
        RowSpec {
            dialect,
            col_slot: &self.col_slot,
            kinds: &self.kinds,
            slot_names: &self.slot_names,
            required: self.required,
        }
    }

    /// The roles of the slots, in slot order.
    pub fn roles(&self) -> Vec<Role> {
        self.slots.iter().map(|s| s.0).collect()
    }
}
