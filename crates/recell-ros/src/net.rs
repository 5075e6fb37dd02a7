//! Who can reach the bridge on the wire.
//!
//! RustDDS binds every UDP socket of a participant to `0.0.0.0` (its
//! `with_only_networks` only picks the interfaces it joins multicast on and
//! advertises; rustdds 0.15 `DomainParticipantBuilder::with_only_networks`
//! says so). So a host on any network of the robot's computer could send it
//! discovery and samples. [`participant`] closes that: right after RustDDS
//! created its sockets (all of them exist when the builder returns), it
//! finds them (the UDP sockets this process gained meanwhile) and
//!
//! - attaches a classic BPF socket filter to each (`SO_ATTACH_FILTER`, no
//!   privilege needed) that drops, in the kernel, every datagram that did not
//!   arrive on one of the configured interfaces (by the receiving interface's
//!   index), and, with an allow-list of peers, every one whose IPv4 source is
//!   not in it (loopback traffic, which only this host can send, passes);
//! - when every configured address is on one interface (the default:
//!   loopback), also binds each socket to that device (`SO_BINDTODEVICE`), so
//!   that nothing is sent elsewhere either and `ss -uanp` shows `%lo`.
//!
//! Linux only (the filters are Linux's); elsewhere the bridge refuses to
//! start unless DDS may use every interface.
//!
//! The one unsafe code outside the test allocator: `setsockopt`,
//! `getsockopt` and `bind` calls on sockets RustDDS owns, which have no safe
//! wrapper (their descriptors come from `/proc/self/fd`).
#![allow(unsafe_code)]

use std::collections::BTreeSet;
use std::net::{IpAddr, Ipv4Addr};

use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder};

use crate::bridge::BridgeError;

/// Most interfaces and peers a filter holds (its jumps are 8-bit).
pub const MAX_FILTER_ENTRIES: usize = 64;

/// Which datagrams the bridge's sockets accept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WireFilter {
    /// Kernel indexes of the interfaces datagrams may arrive on.
    pub interfaces: Vec<u32>,
    /// The device every socket is bound to, when all interfaces are one.
    pub device: Option<String>,
    /// IPv4 sources accepted off loopback (empty: any on those interfaces).
    pub peers: Vec<Ipv4Addr>,
    /// Index of the loopback interface, when it is among `interfaces`.
    pub loopback: Option<u32>,
}

fn net_error(what: &str, e: impl std::fmt::Display) -> BridgeError {
    BridgeError::Setup(format!("{what}: {e}"))
}

/// The local interface (name, index) that holds `address`.
fn interface_of(address: IpAddr) -> Result<(String, u32), BridgeError> {
    let mut found = None;
    // SAFETY: getifaddrs allocates a list we walk read-only and free once.
    unsafe {
        let mut list: *mut libc::ifaddrs = std::ptr::null_mut();
        if libc::getifaddrs(&mut list) != 0 {
            return Err(net_error("getifaddrs", std::io::Error::last_os_error()));
        }
        let mut at = list;
        while !at.is_null() && found.is_none() {
            let ifa = &*at;
            at = ifa.ifa_next;
            if ifa.ifa_addr.is_null() {
                continue;
            }
            let here = match i32::from((*ifa.ifa_addr).sa_family) {
                libc::AF_INET => {
                    let sin = &*(ifa.ifa_addr as *const libc::sockaddr_in);
                    IpAddr::V4(Ipv4Addr::from(u32::from_be(sin.sin_addr.s_addr)))
                }
                libc::AF_INET6 => {
                    let sin6 = &*(ifa.ifa_addr as *const libc::sockaddr_in6);
                    IpAddr::V6(sin6.sin6_addr.s6_addr.into())
                }
                _ => continue,
            };
            if here == address {
                let name = std::ffi::CStr::from_ptr(ifa.ifa_name);
                found = Some((name.to_string_lossy().into_owned(), libc::if_nametoindex(ifa.ifa_name)));
            }
        }
        libc::freeifaddrs(list);
    }
    found.filter(|(_, index)| *index != 0).ok_or_else(|| BridgeError::Name {
        name: address.to_string(),
        reason: "no interface of this host has this address (ros.interfaces)".into(),
    })
}

impl WireFilter {
    /// The filter for DDS on the interfaces holding `addresses`, accepting
    /// off-loopback datagrams from `peers` only (empty: from anyone there).
    pub fn new(addresses: &[IpAddr], peers: &[Ipv4Addr]) -> Result<Self, BridgeError> {
        if addresses.is_empty() {
            return Err(BridgeError::Name { name: "[]".into(), reason: "ros.interfaces names no interface".into() });
        }
        if addresses.len() > MAX_FILTER_ENTRIES || peers.len() > MAX_FILTER_ENTRIES {
            return Err(BridgeError::Name {
                name: format!("{} interfaces, {} peers", addresses.len(), peers.len()),
                reason: format!("at most {MAX_FILTER_ENTRIES} of each"),
            });
        }
        let mut names = BTreeSet::new();
        let mut interfaces = Vec::new();
        let mut loopback = None;
        for a in addresses {
            let (name, index) = interface_of(*a)?;
            if a.is_loopback() {
                loopback = Some(index);
            }
            if !interfaces.contains(&index) {
                interfaces.push(index);
            }
            names.insert(name);
        }
        let device = (names.len() == 1).then(|| names.into_iter().next().unwrap_or_default());
        Ok(Self { interfaces, device, peers: peers.to_vec(), loopback })
    }

    /// The classic BPF program: accept (whole datagram) or drop (0).
    pub fn program(&self, ipv4: bool) -> Vec<libc::sock_filter> {
        const ACCEPT: u32 = u32::MAX;
        let op = |code: u32, jt: u8, jf: u8, k: u32| libc::sock_filter { code: code as u16, jt, jf, k };
        let ld_abs = libc::BPF_LD | libc::BPF_W | libc::BPF_ABS;
        let jeq = libc::BPF_JMP | libc::BPF_JEQ | libc::BPF_K;
        let ret = libc::BPF_RET | libc::BPF_K;
        let ifindex = (libc::SKF_AD_OFF + libc::SKF_AD_IFINDEX) as u32;
        let n = self.interfaces.len();
        let mut p = vec![op(ld_abs, 0, 0, ifindex)];
        // Interface k: on a match jump over the remaining n-1-k tests and the drop.
        for (k, index) in self.interfaces.iter().enumerate() {
            p.push(op(jeq, (n - k) as u8, 0, *index));
        }
        p.push(op(ret, 0, 0, 0));
        if self.peers.is_empty() || !ipv4 {
            p.push(op(ret, 0, 0, ACCEPT));
            return p;
        }
        // The source address check, skipped for loopback (A still holds the index).
        if let Some(lo) = self.loopback {
            p.push(op(jeq, 0, 1, lo));
            p.push(op(ret, 0, 0, ACCEPT));
        }
        let source = (libc::SKF_NET_OFF + 12) as u32;
        p.push(op(ld_abs, 0, 0, source));
        let m = self.peers.len();
        for (k, peer) in self.peers.iter().enumerate() {
            p.push(op(jeq, (m - k) as u8, 0, u32::from(*peer)));
        }
        p.push(op(ret, 0, 0, 0));
        p.push(op(ret, 0, 0, ACCEPT));
        p
    }
}

/// The inodes and descriptors of this process's open sockets.
fn open_sockets() -> Result<BTreeSet<(u64, i32)>, BridgeError> {
    let dir = std::fs::read_dir("/proc/self/fd").map_err(|e| net_error("/proc/self/fd", e))?;
    let mut sockets = BTreeSet::new();
    for entry in dir.flatten() {
        let Ok(fd) = entry.file_name().to_string_lossy().parse::<i32>() else { continue };
        let Ok(target) = std::fs::read_link(entry.path()) else { continue };
        let target = target.to_string_lossy();
        if let Some(inode) = target.strip_prefix("socket:[").and_then(|s| s.strip_suffix(']'))
            && let Ok(inode) = inode.parse()
        {
            sockets.insert((inode, fd));
        }
    }
    Ok(sockets)
}

fn sockopt_int(fd: i32, option: libc::c_int) -> Option<libc::c_int> {
    let mut value: libc::c_int = 0;
    let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: value and len are valid for the call; fd may be stale (then -1).
    let r =
        unsafe { libc::getsockopt(fd, libc::SOL_SOCKET, option, (&mut value as *mut libc::c_int).cast(), &mut len) };
    (r == 0).then_some(value)
}

/// Applies `filter` to the UDP socket `fd`. Returns whether it was one.
fn restrict_socket(fd: i32, filter: &WireFilter) -> Result<bool, BridgeError> {
    if sockopt_int(fd, libc::SO_TYPE) != Some(libc::SOCK_DGRAM) {
        return Ok(false);
    }
    let ipv4 = match sockopt_int(fd, libc::SO_DOMAIN) {
        Some(libc::AF_INET) => true,
        Some(libc::AF_INET6) => false,
        _ => return Ok(false),
    };
    let mut program = filter.program(ipv4);
    let fprog = libc::sock_fprog { len: program.len() as u16, filter: program.as_mut_ptr() };
    // SAFETY: fprog points at `program`, alive for the call; the kernel copies it.
    let r = unsafe {
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_ATTACH_FILTER,
            (&fprog as *const libc::sock_fprog).cast(),
            std::mem::size_of::<libc::sock_fprog>() as libc::socklen_t,
        )
    };
    if r != 0 {
        return Err(net_error("SO_ATTACH_FILTER", std::io::Error::last_os_error()));
    }
    if let Some(device) = &filter.device {
        // SAFETY: the name's bytes are valid for the call.
        let r = unsafe {
            libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_BINDTODEVICE,
                device.as_ptr().cast(),
                device.len() as libc::socklen_t,
            )
        };
        if r != 0 {
            // The filter already holds; without the binding sends may still
            // leave on another interface (RustDDS only sends to the peers it
            // discovered, which the filter confines to these interfaces).
            eprintln!(
                "ros: SO_BINDTODEVICE {device}: {} (the socket filter still applies)",
                std::io::Error::last_os_error()
            );
        }
    }
    Ok(true)
}

/// What the kernel says of one of this process's UDP sockets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UdpSocketState {
    /// File descriptor.
    pub fd: i32,
    /// The device it is bound to (`SO_BINDTODEVICE`), if any.
    pub device: Option<String>,
    /// Instructions of its attached socket filter (0: none).
    pub filter_len: usize,
}

/// Every UDP socket of this process, with its device binding and filter,
/// as the kernel reports them (to check [`participant`]'s work).
pub fn udp_sockets() -> Result<Vec<UdpSocketState>, BridgeError> {
    let mut states = Vec::new();
    for (_, fd) in open_sockets()? {
        if sockopt_int(fd, libc::SO_TYPE) != Some(libc::SOCK_DGRAM)
            || !matches!(sockopt_int(fd, libc::SO_DOMAIN), Some(libc::AF_INET | libc::AF_INET6))
        {
            continue;
        }
        let mut name = [0u8; libc::IFNAMSIZ];
        let mut len = name.len() as libc::socklen_t;
        // SAFETY: name and len are valid buffers for the call.
        let r = unsafe {
            libc::getsockopt(fd, libc::SOL_SOCKET, libc::SO_BINDTODEVICE, name.as_mut_ptr().cast(), &mut len)
        };
        let device = (r == 0 && len > 0)
            .then(|| String::from_utf8_lossy(&name[..len as usize]).trim_end_matches('\0').to_string())
            .filter(|d| !d.is_empty());
        // With a zero length, SO_GET_FILTER reports the program's length.
        let mut filter_len: libc::socklen_t = 0;
        // SAFETY: a null buffer with length 0 only asks for the length.
        let r = unsafe {
            libc::getsockopt(fd, libc::SOL_SOCKET, libc::SO_GET_FILTER, std::ptr::null_mut(), &mut filter_len)
        };
        states.push(UdpSocketState { fd, device, filter_len: if r == 0 { filter_len as usize } else { 0 } });
    }
    Ok(states)
}

/// A DDS participant on `domain_id`, multicast and advertised on
/// `networks`, whose sockets hear only `filter`'s interfaces and peers.
/// Fails when it cannot apply the filter: then the bridge does not start.
pub fn participant(domain_id: u16, networks: &[IpAddr], filter: &WireFilter) -> Result<DomainParticipant, BridgeError> {
    let builder = DomainParticipantBuilder::new(domain_id).with_only_networks(networks.iter().copied());
    let before = open_sockets()?;
    let participant = builder.build().map_err(crate::bridge::setup)?;
    let mut restricted = 0;
    for (_, fd) in open_sockets()?.difference(&before) {
        if restrict_socket(*fd, filter)? {
            restricted += 1;
        }
    }
    // A participant has at least its discovery and user-traffic listeners.
    if restricted < 2 {
        return Err(BridgeError::Setup(format!(
            "found {restricted} DDS sockets to restrict to ros.interfaces; refusing to run unrestricted"
        )));
    }
    Ok(participant)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_is_an_interface_and_other_addresses_are_refused() {
        let f = WireFilter::new(&[IpAddr::V4(Ipv4Addr::LOCALHOST)], &[]).unwrap();
        assert_eq!(f.device.as_deref(), Some("lo"));
        assert_eq!(f.loopback, Some(f.interfaces[0]));
        // Interface test per interface, then the drop and the accept.
        assert_eq!(f.program(true).len(), 1 + 1 + 2);
        let e = WireFilter::new(&["192.0.2.77".parse().unwrap()], &[]).unwrap_err().to_string();
        assert!(e.contains("192.0.2.77") && e.contains("ros.interfaces"), "{e}");
    }

    #[test]
    fn a_peer_list_adds_a_source_check_that_skips_loopback() {
        let peers = ["10.0.0.2".parse().unwrap(), "10.0.0.3".parse().unwrap()];
        let f = WireFilter::new(&[IpAddr::V4(Ipv4Addr::LOCALHOST)], &peers).unwrap();
        let p = f.program(true);
        // ld ifindex, jeq lo, drop, jeq lo, accept, ld src, 2 × jeq, drop, accept.
        assert_eq!(p.len(), 10);
        assert_eq!(p[6].k, u32::from(peers[0]));
        assert_eq!(usize::from(p[6].jt) + 7, p.len() - 1, "a matching peer jumps to the accept");
        assert_eq!(p[8].k, 0);
        // IPv6 sockets get the interface check only.
        assert_eq!(f.program(false).len(), 4);
    }
}
