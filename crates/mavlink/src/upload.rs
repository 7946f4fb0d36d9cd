//! Plans uploaded to vehicles over the MAVLink mission protocol, as a ground station does it:
//! per list (mission, then geofence and rally points where the plan has them) MISSION_COUNT,
//! each MISSION_REQUEST_INT answered with its MISSION_ITEM_INT, the vehicle's MISSION_ACK; then
//! every list read back (MISSION_REQUEST_LIST, MISSION_COUNT, MISSION_REQUEST_INT per item,
//! our MISSION_ACK) and compared with the plan, bit for bit.
//!
//! Timeouts and retries: every step waits [`UploadSettings::answer_timeout`] for the vehicle's
//! answer and sends its last message again, up to [`UploadSettings::tries`] times; so a
//! vehicle that goes silent ends the upload in one error within tries x timeout (5 s by
//! default), and a whole vehicle's upload is cut off after [`UploadSettings::deadline`]. A
//! vehicle's NACK ends it at once. An upload that fails part way is cancelled on the vehicle
//! (MISSION_ACK with MAV_MISSION_OPERATION_CANCELLED) and never reported as done.

use crate::address::{Link, is_bad_frame, is_timeout};
use crate::items::{ListKind, WireItem, mission_ack, mission_count};
use crate::{AUTOPILOT_COMPONENT_ID, GCS_COMPONENT_ID, GCS_SYSTEM_ID, MavMessage};
use mavlink::MavConnection;
use mavlink::dialects::common::*;
use std::time::{Duration, Instant};

/// How long an upload waits for a vehicle's first heartbeat (MAVLink's come at 1 Hz).
pub const HEARTBEAT_WAIT: Duration = Duration::from_secs(3);

#[derive(Debug, Clone, Copy)]
pub struct UploadSettings {
    /// How long each step waits for the vehicle's answer before asking again.
    pub answer_timeout: Duration,
    /// How many times each step is tried.
    pub tries: u32,
    /// The most one vehicle's upload and read-back may take.
    pub deadline: Duration,
    pub read_back: bool,
}

impl Default for UploadSettings {
    fn default() -> Self {
        UploadSettings {
            answer_timeout: Duration::from_secs(1),
            tries: 5,
            deadline: Duration::from_secs(120),
            read_back: true,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum UploadError {
    #[error(
        "vehicle {sysid} did not answer {what} ({tries} tries, {timeout_s} s apart): is it on \
         this link with system id {sysid}?"
    )]
    NoAnswer {
        sysid: u8,
        what: String,
        tries: u32,
        timeout_s: f64,
    },
    #[error(
        "vehicle {sysid} was not heard (no HEARTBEAT in {waited_s} s): is it on this link with \
         system id {sysid}?"
    )]
    NoHeartbeat { sysid: u8, waited_s: f64 },
    #[error("vehicle {sysid} refused its {list}: {result}")]
    Refused {
        sysid: u8,
        list: &'static str,
        result: String,
    },
    #[error("vehicle {sysid}'s {list} read back is not the plan's: {detail}")]
    Mismatch {
        sysid: u8,
        list: &'static str,
        detail: String,
    },
    #[error("vehicle {sysid}'s upload took longer than {deadline_s} s and was cancelled")]
    Deadline { sysid: u8, deadline_s: f64 },
    #[error("the link failed while talking to vehicle {sysid}: {reason}")]
    Link { sysid: u8, reason: String },
}

/// What one vehicle received.
#[derive(Debug, Clone, PartialEq)]
pub struct UploadReport {
    pub sysid: u8,
    /// Each list sent and its length.
    pub lists: Vec<(ListKind, usize)>,
    /// Messages sent again after a timeout.
    pub resent: u32,
    pub read_back: bool,
}

/// One conversation with one vehicle: our heartbeat at 1 Hz, the vehicle's answers picked out
/// of whatever else the link carries.
struct Conversation<'a> {
    link: &'a Link,
    sysid: u8,
    sequence: u8,
    next_heartbeat: Instant,
    deadline: Instant,
    settings: UploadSettings,
    resent: u32,
}

/// What a wait saw: the answer wanted, or the vehicle's refusal.
enum Heard<T> {
    Wanted(T),
    Refused(MavMissionResult),
}

impl<'a> Conversation<'a> {
    fn new(link: &'a Link, sysid: u8, settings: UploadSettings) -> Self {
        Conversation {
            link,
            sysid,
            sequence: 0,
            next_heartbeat: Instant::now(),
            deadline: Instant::now() + settings.deadline,
            settings,
            resent: 0,
        }
    }

    fn send(&mut self, message: &MavMessage) -> Result<(), UploadError> {
        let header = mavlink::MavHeader {
            system_id: u32::from(GCS_SYSTEM_ID),
            component_id: GCS_COMPONENT_ID,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.link
            .send(&header, message)
            .map(|_| ())
            .map_err(|e| UploadError::Link {
                sysid: self.sysid,
                reason: e.to_string(),
            })
    }

    fn heartbeat_if_due(&mut self) -> Result<(), UploadError> {
        if Instant::now() < self.next_heartbeat {
            return Ok(());
        }
        self.next_heartbeat = Instant::now() + Duration::from_secs(1);
        self.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }))
    }

    /// Waits up to one answer timeout for a message from the vehicle that `pick` takes.
    fn wait<T>(
        &mut self,
        mut pick: impl FnMut(&MavMessage) -> Option<Heard<T>>,
    ) -> Result<Option<Heard<T>>, UploadError> {
        let until = Instant::now() + self.settings.answer_timeout;
        while Instant::now() < until {
            if Instant::now() >= self.deadline {
                return Err(UploadError::Deadline {
                    sysid: self.sysid,
                    deadline_s: self.settings.deadline.as_secs_f64(),
                });
            }
            self.heartbeat_if_due()?;
            match self.link.recv() {
                Ok((header, message)) => {
                    if header.system_id != u32::from(self.sysid) {
                        continue;
                    }
                    if let Some(heard) = pick(&message) {
                        return Ok(Some(heard));
                    }
                }
                Err(e) if is_timeout(&e) || is_bad_frame(&e) => {}
                Err(e) => {
                    return Err(UploadError::Link {
                        sysid: self.sysid,
                        reason: e.to_string(),
                    });
                }
            }
        }
        Ok(None)
    }

    fn no_answer(&self, what: &str) -> UploadError {
        UploadError::NoAnswer {
            sysid: self.sysid,
            what: what.to_string(),
            tries: self.settings.tries,
            timeout_s: self.settings.answer_timeout.as_secs_f64(),
        }
    }

    /// Sends `message` until the vehicle answers as `pick` wants, up to the tries.
    fn ask<T>(
        &mut self,
        message: &MavMessage,
        what: &str,
        list: ListKind,
        mut pick: impl FnMut(&MavMessage) -> Option<Heard<T>>,
    ) -> Result<T, UploadError> {
        for attempt in 0..self.settings.tries {
            if attempt > 0 {
                self.resent += 1;
            }
            self.send(message)?;
            match self.wait(&mut pick)? {
                Some(Heard::Wanted(t)) => return Ok(t),
                Some(Heard::Refused(result)) => return Err(self.refused(list, result)),
                None => {}
            }
        }
        Err(self.no_answer(what))
    }

    fn refused(&self, list: ListKind, result: MavMissionResult) -> UploadError {
        UploadError::Refused {
            sysid: self.sysid,
            list: list.label(),
            result: format!("{result:?}"),
        }
    }

    fn target(&self) -> (u8, u8) {
        (self.sysid, AUTOPILOT_COMPONENT_ID)
    }

    fn ack(&mut self, list: ListKind, result: MavMissionResult) -> Result<(), UploadError> {
        self.send(&mission_ack(result, list.mav(), self.target()))
    }

    /// Waits for the vehicle's heartbeat: it is there, and knows we are. Heartbeats come at
    /// 1 Hz, so this waits [`HEARTBEAT_WAIT`] at least, whatever the answer timeout.
    fn meet(&mut self) -> Result<(), UploadError> {
        let waited = HEARTBEAT_WAIT.max(self.settings.answer_timeout * self.settings.tries);
        let until = Instant::now() + waited;
        while Instant::now() < until {
            let heard =
                self.wait(|m| matches!(m, MavMessage::HEARTBEAT(_)).then_some(Heard::Wanted(())))?;
            if heard.is_some() {
                return Ok(());
            }
        }
        Err(UploadError::NoHeartbeat {
            sysid: self.sysid,
            waited_s: waited.as_secs_f64(),
        })
    }

    /// Sends one list; the vehicle's MISSION_ACK (accepted) ends it.
    fn upload(&mut self, list: ListKind, items: &[WireItem]) -> Result<(), UploadError> {
        let mut last_sent = mission_count(items.len() as u16, list.mav(), self.target());
        let mut sent = vec![false; items.len()];
        let mut silent_tries = 0;
        self.send(&last_sent)?;
        loop {
            let heard = self.wait(|m| request_or_ack(m, list))?;
            match heard {
                Some(Heard::Wanted(Answer::Request(seq))) => {
                    let Some(item) = items.get(usize::from(seq)) else {
                        return Err(UploadError::Refused {
                            sysid: self.sysid,
                            list: list.label(),
                            result: format!("it asked for item {seq} of {}", items.len()),
                        });
                    };
                    last_sent = MavMessage::MISSION_ITEM_INT(item.to_message(
                        seq,
                        list,
                        self.target(),
                        seq == 0,
                    ));
                    sent[usize::from(seq)] = true;
                    silent_tries = 0;
                    self.send(&last_sent)?;
                }
                Some(Heard::Wanted(Answer::Accepted)) if sent.iter().all(|&s| s) => return Ok(()),
                Some(Heard::Wanted(Answer::Accepted)) => {
                    // An accept before it had every item: a stale ACK from an earlier
                    // transfer, or a vehicle that lost count. Neither is a finished upload.
                    if sent.iter().any(|&s| s) {
                        return Err(UploadError::Refused {
                            sysid: self.sysid,
                            list: list.label(),
                            result: "it accepted the list before asking for every item".into(),
                        });
                    }
                }
                Some(Heard::Refused(result)) => return Err(self.refused(list, result)),
                None => {
                    silent_tries += 1;
                    if silent_tries >= self.settings.tries {
                        return Err(self.no_answer(&format!(
                            "the {} upload ({} of {} items sent)",
                            list.label(),
                            sent.iter().filter(|&&s| s).count(),
                            items.len()
                        )));
                    }
                    self.resent += 1;
                    self.send(&last_sent)?;
                }
            }
        }
    }

    /// Reads one list back.
    fn download(&mut self, list: ListKind) -> Result<Vec<WireItem>, UploadError> {
        let (target_system, target_component) = self.target();
        let request = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system,
            target_component,
            mission_type: list.mav(),
        });
        let count = self.ask(
            &request,
            &format!("the {} length", list.label()),
            list,
            |m| match m {
                MavMessage::MISSION_COUNT(c) if c.mission_type == list.mav() => {
                    Some(Heard::Wanted(c.count))
                }
                MavMessage::MISSION_ACK(a) => refusal(a, list),
                _ => None,
            },
        )?;
        let mut items = Vec::with_capacity(usize::from(count));
        for seq in 0..count {
            let request = MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system,
                target_component,
                mission_type: list.mav(),
            });
            let what = format!("the request for {} item {seq}", list.label());
            items.push(self.ask(&request, &what, list, |m| match m {
                MavMessage::MISSION_ITEM_INT(it)
                    if it.seq == seq && it.mission_type == list.mav() =>
                {
                    Some(Heard::Wanted(WireItem::of_message(it)))
                }
                MavMessage::MISSION_ACK(a) => refusal(a, list),
                _ => None,
            })?);
        }
        self.ack(list, MavMissionResult::MAV_MISSION_ACCEPTED)?;
        Ok(items)
    }
}

enum Answer {
    Request(u16),
    Accepted,
}

#[allow(deprecated)] // MISSION_REQUEST: older vehicles still ask with it
fn request_or_ack(m: &MavMessage, list: ListKind) -> Option<Heard<Answer>> {
    match m {
        MavMessage::MISSION_REQUEST_INT(r) if r.mission_type == list.mav() => {
            Some(Heard::Wanted(Answer::Request(r.seq)))
        }
        MavMessage::MISSION_REQUEST(r) if r.mission_type == list.mav() => {
            Some(Heard::Wanted(Answer::Request(r.seq)))
        }
        MavMessage::MISSION_ACK(a) if a.mission_type == list.mav() => {
            Some(refusal(a, list).unwrap_or(Heard::Wanted(Answer::Accepted)))
        }
        _ => None,
    }
}

fn refusal<T>(a: &MISSION_ACK_DATA, list: ListKind) -> Option<Heard<T>> {
    (a.mission_type == list.mav() && a.mavtype != MavMissionResult::MAV_MISSION_ACCEPTED)
        .then_some(Heard::Refused(a.mavtype))
}

/// The first difference between what was sent and what came back.
fn difference(sent: &[WireItem], back: &[WireItem]) -> Option<String> {
    if sent.len() != back.len() {
        return Some(format!(
            "{} items sent, {} read back",
            sent.len(),
            back.len()
        ));
    }
    let k = sent.iter().zip(back).position(|(a, b)| a != b)?;
    Some(format!(
        "item {k} was sent as {:?} and read back as {:?}",
        sent[k], back[k]
    ))
}

/// Uploads a plan's lists to vehicle `sysid` (component 1) and, unless told not to, reads each
/// back and compares. Lists: mission, geofence, rally points; the geofence and rally points
/// only where the plan has them.
pub fn upload_plan(
    link: &Link,
    sysid: u8,
    lists: &[Vec<WireItem>; 3],
    settings: UploadSettings,
) -> Result<UploadReport, UploadError> {
    let mut c = Conversation::new(link, sysid, settings);
    c.meet()?;
    let sent: Vec<(ListKind, &[WireItem])> = ListKind::ALL
        .into_iter()
        .zip(lists.iter())
        .filter(|(kind, items)| *kind == ListKind::Mission || !items.is_empty())
        .map(|(kind, items)| (kind, items.as_slice()))
        .collect();
    for &(kind, items) in &sent {
        if let Err(e) = c.upload(kind, items) {
            // Tell the vehicle to drop what it has of this list; it may not hear us.
            let _ = c.ack(kind, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED);
            return Err(e);
        }
    }
    if settings.read_back {
        for &(kind, items) in &sent {
            let back = c.download(kind)?;
            if let Some(detail) = difference(items, &back) {
                return Err(UploadError::Mismatch {
                    sysid,
                    list: kind.label(),
                    detail,
                });
            }
        }
    }
    Ok(UploadReport {
        sysid,
        lists: sent.iter().map(|&(k, items)| (k, items.len())).collect(),
        resent: c.resent,
        read_back: settings.read_back,
    })
}

/// Downloads one list from vehicle `sysid`, as a ground station shows a vehicle's plan.
pub fn download_list(
    link: &Link,
    sysid: u8,
    list: ListKind,
    settings: UploadSettings,
) -> Result<Vec<WireItem>, UploadError> {
    let mut c = Conversation::new(link, sysid, settings);
    c.meet()?;
    c.download(list)
}

/// One vehicle's plan, ready to upload.
#[derive(Debug, Clone)]
pub struct VehiclePlan {
    /// What the plan is called in messages (its file).
    pub name: String,
    pub sysid: u8,
    pub lists: [Vec<WireItem>; 3],
}

/// A `.plan` text's three lists in wire form.
pub fn plan_lists(text: &str) -> Result<[Vec<WireItem>; 3], String> {
    terrasweep_core::formats::qgc_plan::read_protocol_plan(text)
        .and_then(|plan| crate::items::wire_lists(&plan))
}

/// A `.plan` file's lists; an error names the file.
pub fn read_plan_file(path: &std::path::Path) -> Result<[Vec<WireItem>; 3], String> {
    let text = terrasweep_core::io::read_text(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    plan_lists(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Each plan to its vehicle over one link, in order; `done` hears each vehicle's report as it
/// finishes. The first vehicle that fails ends it, in one error that names the plan and the
/// vehicles that had theirs before.
pub fn upload_all(
    link: &Link,
    plans: &[VehiclePlan],
    settings: UploadSettings,
    done: &mut dyn FnMut(&VehiclePlan, &UploadReport),
) -> Result<Vec<UploadReport>, String> {
    let mut reports: Vec<UploadReport> = Vec::new();
    for plan in plans {
        let report = upload_plan(link, plan.sysid, &plan.lists, settings).map_err(|e| {
            let before: Vec<String> = reports.iter().map(|r| r.sysid.to_string()).collect();
            let had = if before.is_empty() {
                String::new()
            } else {
                format!(" (vehicles {} have theirs)", before.join(", "))
            };
            format!("{}: {e}{had}", plan.name)
        })?;
        done(plan, &report);
        reports.push(report);
    }
    Ok(reports)
}

/// One line per vehicle: what it received and whether it was read back.
pub fn report_line(plan: &VehiclePlan, r: &UploadReport) -> String {
    let lists: Vec<String> = r
        .lists
        .iter()
        .map(|(kind, n)| match kind {
            ListKind::Mission => format!("mission {n} items"),
            other => format!("{} {n}", other.label()),
        })
        .collect();
    let checked = if r.read_back {
        "uploaded and read back intact"
    } else {
        "uploaded (not read back)"
    };
    format!(
        "vehicle {}: {} ({}) {checked}; {} messages sent again",
        r.sysid,
        plan.name,
        lists.join(", "),
        r.resent
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_difference_is_named() {
        let a = WireItem::waypoint(35.0, 138.0, 1000.0);
        let b = WireItem::waypoint(35.0, 138.0, 1001.0);
        assert_eq!(difference(&[a, b], &[a, b]), None);
        assert!(
            difference(&[a, b], &[a])
                .unwrap()
                .contains("2 items sent, 1 read back")
        );
        assert!(difference(&[a, b], &[a, a]).unwrap().starts_with("item 1"));
    }
}
