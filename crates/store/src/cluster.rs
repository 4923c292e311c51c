//! A cluster of etcd members of our own on loopback (`leaseway run --etcd-members 3`, and
//! the fault tests), each of which can be killed, paused, resumed and restarted.

use crate::etcd::{
    free_ports, metrics_url, new_data_dir, options, spawn_member, EtcdMember, ServerTls,
};
use crate::Access;
use crate::StoreError;
use std::path::PathBuf;
use std::process::Child;
use std::time::{Duration, Instant};

/// One member: how to start it again, and its process while it runs.
struct Member {
    name: String,
    data_dir: PathBuf,
    client_url: String,
    peer_url: String,
    /// Where it serves `/metrics` over plain HTTP (see `EtcdServer::metrics_url`).
    metrics_url: String,
    child: Option<Child>,
}

/// `n` etcd members on free loopback ports, data on tmpfs; stopped and removed when
/// dropped.
pub struct EtcdCluster {
    members: Vec<Member>,
    initial_cluster: String,
    tls: Option<ServerTls>,
    /// How the leader probe connects (with the directory's client certificate under TLS).
    probe: Access,
}

impl EtcdCluster {
    /// Starts `n` members and waits until the cluster has a leader.
    pub fn start(n: usize) -> Result<EtcdCluster, StoreError> {
        EtcdCluster::start_with(n, None)
    }

    /// As [`EtcdCluster::start`], the members serving their clients and each other over
    /// TLS with `tls`' certificates if given.
    pub fn start_with(n: usize, tls: Option<&ServerTls>) -> Result<EtcdCluster, StoreError> {
        let mut members = Vec::with_capacity(n);
        for i in 0..n {
            let [cp, pp, mp] = free_ports()?;
            let client_url = ServerTls::url(tls, cp);
            members.push(Member {
                name: format!("m{i}"),
                data_dir: new_data_dir(),
                metrics_url: metrics_url(tls, &client_url, mp),
                client_url,
                peer_url: ServerTls::url(tls, pp),
                child: None,
            });
        }
        let initial_cluster = members
            .iter()
            .map(|m| format!("{}={}", m.name, m.peer_url))
            .collect::<Vec<_>>()
            .join(",");
        let probe = Access {
            user: None,
            tls: match tls {
                Some(t) => Some(t.client().map_err(|why| StoreError::Unavailable {
                    endpoint: "etcd TLS".into(),
                    why,
                })?),
                None => None,
            },
        };
        let mut c = EtcdCluster {
            members,
            initial_cluster,
            tls: tls.cloned(),
            probe,
        };
        for i in 0..n {
            c.spawn(i)?;
        }
        c.wait_for_leader(Duration::from_secs(30))?;
        Ok(c)
    }

    /// Every member's client URL, in order.
    pub fn client_urls(&self) -> Vec<String> {
        self.members.iter().map(|m| m.client_url.clone()).collect()
    }

    /// Every member's plain-HTTP `/metrics` URL, in order.
    pub fn metrics_urls(&self) -> Vec<String> {
        self.members.iter().map(|m| m.metrics_url.clone()).collect()
    }

    fn spawn(&mut self, i: usize) -> Result<(), StoreError> {
        let m = &self.members[i];
        let child = spawn_member(&EtcdMember {
            name: &m.name,
            data_dir: &m.data_dir,
            client_url: &m.client_url,
            peer_url: &m.peer_url,
            initial_cluster: &self.initial_cluster,
            tls: self.tls.as_ref(),
            metrics_url: &m.metrics_url,
        })?;
        self.members[i].child = Some(child);
        Ok(())
    }

    fn signal(&self, i: usize, sig: i32) {
        if let Some(c) = &self.members[i].child {
            // SAFETY: a signal to our own child by pid has no memory effects.
            unsafe {
                libc::kill(c.id() as i32, sig);
            }
        }
    }

    /// Kills member `i` (SIGKILL); its data stays for a restart.
    pub fn kill(&mut self, i: usize) {
        self.signal(i, libc::SIGKILL);
        if let Some(mut c) = self.members[i].child.take() {
            let _ = c.wait();
        }
    }

    /// Freezes member `i` (SIGSTOP): it holds its connections and answers nothing.
    pub fn pause(&self, i: usize) {
        self.signal(i, libc::SIGSTOP);
    }

    /// Lets a paused member `i` go on (SIGCONT).
    pub fn resume(&self, i: usize) {
        self.signal(i, libc::SIGCONT);
    }

    /// Starts a killed member `i` again on its own data.
    pub fn restart(&mut self, i: usize) -> Result<(), StoreError> {
        if self.members[i].child.is_none() {
            self.spawn(i)?;
        }
        Ok(())
    }

    /// The member that leads now, if one does (asked of each running member).
    pub fn leader(&self) -> Option<usize> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .ok()?;
        rt.block_on(async {
            for m in self.members.iter().filter(|m| m.child.is_some()) {
                let opts = options(&self.probe)
                    .with_connect_timeout(Duration::from_millis(500))
                    .with_timeout(Duration::from_millis(500));
                let Ok(mut c) =
                    etcd_client::Client::connect([m.client_url.as_str()], Some(opts)).await
                else {
                    continue;
                };
                let Ok(st) = c.status().await else { continue };
                let leader = st.leader();
                if leader == 0 {
                    continue;
                }
                let Ok(list) = c.member_list().await else {
                    continue;
                };
                let name = list
                    .members()
                    .iter()
                    .find(|x| x.id() == leader)
                    .map(|x| x.name().to_string())?;
                return self.members.iter().position(|m| m.name == name);
            }
            None
        })
    }

    /// Waits until some member reports a leader.
    pub fn wait_for_leader(&self, within: Duration) -> Result<usize, StoreError> {
        let deadline = Instant::now() + within;
        loop {
            if let Some(l) = self.leader() {
                return Ok(l);
            }
            if Instant::now() > deadline {
                return Err(StoreError::Unavailable {
                    endpoint: self.client_urls().join(","),
                    why: format!("no leader within {} s", within.as_secs()),
                });
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for EtcdCluster {
    fn drop(&mut self) {
        for i in 0..self.members.len() {
            self.resume(i);
            self.kill(i);
            let _ = std::fs::remove_dir_all(&self.members[i].data_dir);
        }
    }
}
