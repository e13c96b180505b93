//! Raw CDR over DDS (RustDDS) for `bag record` and `bag play`: readers and writers that move
//! serialized payloads without decoding them, graph discovery of publishers with their QoS,
//! and the conversions between rosbag2's offered-QoS profiles and DDS QoS policies.
//!
//! Why RustDDS directly rather than ros2-client's typed `Subscription<M>`: a recorder must take
//! any type, including ones ste-msgs has no struct for, byte for byte. RustDDS hands a
//! deserializer adapter the payload after its 4-byte encapsulation header together with the
//! representation identifier; [`RawAdapter`] keeps those bytes and puts the header back, which
//! is what rosbag2 stores (`00 01 00 00` for little-endian CDR).

use std::collections::BTreeMap;

use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder, RTPSEntity,
    RepresentationIdentifier, Timestamp, TopicKind,
};
use ste_rosbag::{QosDuration, QosProfile};

/// mio 1 as RustDDS uses it (readers register with its `Poll`).
pub use rustdds::mio1;

/// One serialized message: the CDR encapsulation header followed by the payload, as rosbag2
/// stores it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

/// Decode/encode errors of [`RawAdapter`].
#[derive(Debug, thiserror::Error)]
pub enum RawError {
    /// A payload shorter than the 4-byte encapsulation header.
    #[error("serialized message of {0} bytes is shorter than its 4-byte CDR header")]
    Short(usize),
    /// A representation other than plain CDR (little or big endian).
    #[error(
        "representation {0:?} is not plain CDR; only CDR_LE and CDR_BE are recorded and played"
    )]
    Representation([u8; 2]),
}

/// The adapter that keeps (reader) or writes (writer) payload bytes unchanged.
pub struct RawAdapter;

/// The decoder [`RawAdapter`] uses: a copy of the bytes.
#[derive(Clone)]
pub struct RawDecoder;

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = RawError;
    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, RawError> {
        let mut v = Vec::with_capacity(input_bytes.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        // Options: rmw writes 0; RustDDS does not pass the received ones on.
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input_bytes);
        Ok(RawCdr(v))
    }
}

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = RawError;
    type Decoded = RawCdr;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }
    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl SerializerAdapter<RawCdr> for RawAdapter {
    type Error = RawError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawCdr) -> Result<rustdds::bytes::Bytes, RawError> {
        let v = &value.0;
        if v.len() < 4 {
            return Err(RawError::Short(v.len()));
        }
        if v[0..2] != RepresentationIdentifier::CDR_LE.to_bytes() {
            return Err(RawError::Representation([v[0], v[1]]));
        }
        Ok(rustdds::bytes::Bytes::copy_from_slice(&v[4..]))
    }
}

/// A raw reader.
pub type RawReader = rustdds::no_key::SimpleDataReader<RawCdr, RawAdapter>;
/// A raw writer.
pub type RawWriter = rustdds::no_key::DataWriter<RawCdr, RawAdapter>;

/// `ROS_DOMAIN_ID` (0 when unset or empty); an error names the bad value.
pub fn domain_id() -> anyhow::Result<u16> {
    match std::env::var("ROS_DOMAIN_ID")
        .ok()
        .as_deref()
        .map(str::trim)
    {
        None | Some("") => Ok(0),
        Some(s) => {
            s.parse::<u16>().ok().filter(|d| *d <= 232).ok_or_else(|| {
                anyhow::anyhow!("ROS_DOMAIN_ID=`{s}`: expected an integer in 0..=232")
            })
        }
    }
}

/// A DDS participant in `ROS_DOMAIN_ID`'s domain.
pub fn participant() -> anyhow::Result<DomainParticipant> {
    let domain = domain_id()?;
    DomainParticipantBuilder::new(domain)
        .build()
        .map_err(|e| anyhow::anyhow!("cannot create a DDS participant in domain {domain}: {e:?}"))
}

/// ROS topic name (`/scan`) → DDS topic name (`rt/scan`).
pub fn dds_topic(ros: &str) -> String {
    format!("rt{}", if ros.starts_with('/') { "" } else { "/" }) + ros
}

/// DDS topic name → ROS topic name; `None` for non-topic DDS names (services, discovery).
pub fn ros_topic(dds: &str) -> Option<String> {
    dds.strip_prefix("rt/").map(|t| format!("/{t}"))
}

/// ROS type name (`sensor_msgs/msg/LaserScan`) → DDS type name
/// (`sensor_msgs::msg::dds_::LaserScan_`).
pub fn dds_type(ros: &str) -> String {
    let parts: Vec<&str> = ros.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, ty] => format!("{pkg}::{kind}::dds_::{ty}_"),
        [pkg, ty] => format!("{pkg}::msg::dds_::{ty}_"),
        _ => ros.to_string(),
    }
}

/// DDS type name → ROS type name; `None` when it is not a ROS 2 type name.
pub fn ros_type(dds: &str) -> Option<String> {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", ty] => Some(format!("{pkg}/{kind}/{}", ty.strip_suffix('_')?)),
        _ => None,
    }
}

/// An RTPS timestamp in ns since the Unix epoch.
pub fn timestamp_ns(t: Timestamp) -> u64 {
    let ticks = t.to_ticks();
    let secs = ticks >> 32;
    let frac = ticks & 0xffff_ffff;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32)
}

/// ns since the Unix epoch → RTPS timestamp.
pub fn timestamp_from_ns(ns: u64) -> Timestamp {
    let secs = ns / 1_000_000_000;
    let rem = ns % 1_000_000_000;
    // Round up so that converting back gives the same nanoseconds.
    let frac = (rem << 32).div_ceil(1_000_000_000);
    Timestamp::from_ticks((secs << 32) + frac.min(0xffff_ffff))
}

/// One publisher seen in discovery.
#[derive(Debug, Clone)]
pub struct DiscoveredPublisher {
    /// ROS topic name.
    pub topic: String,
    /// ROS type name.
    pub type_name: String,
    /// Its offered QoS as rosbag2 records it (history is not discovered: `unknown`, depth 0).
    pub qos: QosProfile,
    /// `RIHS01_...` hash from the writer's user data (`typehash=...;`, Iron and later), if any.
    pub type_hash: Option<String>,
}

fn duration_qos(d: rustdds::Duration) -> QosDuration {
    if d == rustdds::Duration::INFINITE {
        return QosDuration::INFINITE;
    }
    let ns = d.to_nanoseconds();
    QosDuration {
        sec: ns.div_euclid(1_000_000_000),
        nsec: ns.rem_euclid(1_000_000_000),
    }
}

/// The ROS publishers other participants announce (our own participant's writers excluded),
/// sorted by topic.
pub fn discovered_publishers(dp: &DomainParticipant) -> Vec<DiscoveredPublisher> {
    let me = dp.guid().prefix;
    let mut out = Vec::new();
    for w in dp.discovered_writers() {
        let p = &w.publication_topic_data;
        if p.key.prefix == me {
            continue;
        }
        let (Some(topic), Some(type_name)) = (ros_topic(&p.topic_name), ros_type(&p.type_name))
        else {
            continue;
        };
        let mut qos = QosProfile {
            reliability: match p.reliability {
                Some(Reliability::Reliable { .. }) => "reliable",
                // DDS's default for a writer is reliable; an absent policy in SEDP means default.
                None => "reliable",
                Some(Reliability::BestEffort) => "best_effort",
            }
            .into(),
            durability: match p.durability {
                Some(Durability::TransientLocal) => "transient_local",
                Some(Durability::Transient) | Some(Durability::Persistent) => "transient_local",
                _ => "volatile",
            }
            .into(),
            ..QosProfile::default()
        };
        if let Some(d) = p.deadline {
            qos.deadline = duration_qos(d.0);
        }
        if let Some(l) = p.lifespan {
            qos.lifespan = duration_qos(l.duration);
        }
        if let Some(l) = p.liveliness {
            qos.liveliness = match l {
                rustdds::policy::Liveliness::Automatic { .. } => "automatic",
                _ => "manual_by_topic",
            }
            .into();
            qos.liveliness_lease_duration = duration_qos(l.duration());
        }
        let user = String::from_utf8_lossy(&w.user_data);
        let type_hash = user.split(';').find_map(|kv| {
            kv.strip_prefix("typehash=")
                .map(|h| h.trim_end_matches('\0').to_string())
        });
        out.push(DiscoveredPublisher {
            topic,
            type_name,
            qos,
            type_hash,
        });
    }
    out.sort_by(|a, b| a.topic.cmp(&b.topic));
    out
}

/// Group publishers by topic.
pub fn by_topic(pubs: Vec<DiscoveredPublisher>) -> BTreeMap<String, Vec<DiscoveredPublisher>> {
    let mut m: BTreeMap<String, Vec<DiscoveredPublisher>> = BTreeMap::new();
    for p in pubs {
        m.entry(p.topic.clone()).or_default().push(p);
    }
    m
}

/// Reader QoS that matches every offered profile (rosbag2's rule): reliable only when every
/// publisher is reliable, transient local only when every publisher is; a deep history so that
/// bursts wait in the reader rather than being dropped.
pub fn reader_qos(offered: &[QosProfile], depth: i32) -> QosPolicies {
    let reliable = !offered.is_empty() && offered.iter().all(|q| q.reliability == "reliable");
    let durable = !offered.is_empty() && offered.iter().all(|q| q.durability == "transient_local");
    QosPolicyBuilder::new()
        .reliability(if reliable {
            Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(100),
            }
        } else {
            Reliability::BestEffort
        })
        .durability(if durable {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .history(History::KeepLast { depth })
        .build()
}

/// Writer QoS for a profile (what `bag play` offers): the recorded reliability and durability;
/// KEEP_LAST with the recorded depth when known, else `default_depth`.
pub fn writer_qos(q: &QosProfile, default_depth: i32) -> QosPolicies {
    let depth = if q.history == "keep_last" && q.depth > 0 {
        i32::try_from(q.depth).unwrap_or(i32::MAX)
    } else {
        default_depth
    };
    let history = if q.history == "keep_all" {
        History::KeepAll
    } else {
        History::KeepLast { depth }
    };
    QosPolicyBuilder::new()
        .reliability(if q.reliability == "best_effort" {
            Reliability::BestEffort
        } else {
            Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(100),
            }
        })
        .durability(if q.durability == "transient_local" {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .history(history)
        .build()
}

/// A raw reader on a ROS topic.
pub fn create_reader(
    dp: &DomainParticipant,
    topic: &str,
    type_name: &str,
    qos: &QosPolicies,
) -> anyhow::Result<RawReader> {
    let t = dp
        .create_topic(dds_topic(topic), dds_type(type_name), qos, TopicKind::NoKey)
        .map_err(|e| anyhow::anyhow!("cannot create DDS topic {topic}: {e:?}"))?;
    let sub = dp
        .create_subscriber(qos)
        .map_err(|e| anyhow::anyhow!("cannot create a DDS subscriber for {topic}: {e:?}"))?;
    sub.create_simple_datareader_no_key::<RawCdr, RawAdapter>(&t, Some(qos.clone()))
        .map_err(|e| anyhow::anyhow!("cannot subscribe {topic} ({type_name}): {e:?}"))
}

/// A raw writer on a ROS topic.
pub fn create_writer(
    dp: &DomainParticipant,
    topic: &str,
    type_name: &str,
    qos: &QosPolicies,
) -> anyhow::Result<RawWriter> {
    let t = dp
        .create_topic(dds_topic(topic), dds_type(type_name), qos, TopicKind::NoKey)
        .map_err(|e| anyhow::anyhow!("cannot create DDS topic {topic}: {e:?}"))?;
    let publ = dp
        .create_publisher(qos)
        .map_err(|e| anyhow::anyhow!("cannot create a DDS publisher for {topic}: {e:?}"))?;
    publ.create_datawriter_no_key::<RawCdr, RawAdapter>(&t, Some(qos.clone()))
        .map_err(|e| anyhow::anyhow!("cannot advertise {topic} ({type_name}): {e:?}"))
}

#[allow(clippy::disallowed_methods)] // the recorder and player own the wall clock
/// Wall-clock ns since the Unix epoch.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        assert_eq!(dds_topic("/scan"), "rt/scan");
        assert_eq!(
            ros_topic("rt/camera/camera/color/image_raw").as_deref(),
            Some("/camera/camera/color/image_raw")
        );
        assert_eq!(ros_topic("rq/x/get_parametersRequest"), None);
        assert_eq!(
            dds_type("sensor_msgs/msg/LaserScan"),
            "sensor_msgs::msg::dds_::LaserScan_"
        );
        assert_eq!(
            ros_type("sensor_msgs::msg::dds_::LaserScan_").as_deref(),
            Some("sensor_msgs/msg/LaserScan")
        );
        assert_eq!(ros_type("DCPSParticipant"), None);
    }

    #[test]
    fn timestamps_round_trip() {
        for ns in [
            0u64,
            1,
            999_999_999,
            1_700_000_000_123_456_789,
            1_765_000_000_000_000_001,
        ] {
            assert_eq!(timestamp_ns(timestamp_from_ns(ns)), ns, "{ns}");
        }
    }

    #[test]
    fn raw_adapter_keeps_bytes() {
        let payload = [0u8, 1, 0, 0, 5, 0, 0, 0, b'h', b'e', b'l', b'l', b'o'];
        let enc = RawAdapter::to_bytes(&RawCdr(payload.to_vec())).unwrap();
        let back = RawDecoder
            .decode_bytes(&enc, RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert_eq!(back.0, payload);
        assert!(RawAdapter::to_bytes(&RawCdr(vec![0, 1])).is_err());
        assert!(RawAdapter::to_bytes(&RawCdr(vec![0, 7, 0, 0])).is_err());
    }

    #[test]
    fn reader_qos_follows_the_weakest_publisher() {
        let be = reader_qos(&[QosProfile::default(), QosProfile::best_effort()], 10);
        assert!(!be.is_reliable());
        let rel = reader_qos(&[QosProfile::default()], 10);
        assert!(rel.is_reliable() && rel.is_volatile());
        let tl = reader_qos(&[QosProfile::transient_local()], 10);
        assert!(!tl.is_volatile());
    }
}
