//! etcd's own figures for the scaling study, from the Prometheus page it serves on each
//! client URL (`/metrics`): the database's size and what its gRPC server received and sent.

use anyhow::{bail, Context, Result};
use std::collections::HashMap;
use std::io::{Read, Write};
use std::time::Duration;

/// The largest page taken (etcd's is about 200 kB).
const MAX_PAGE: u64 = 8 << 20;

/// One reading of every member: each metric summed over its label sets and members,
/// except the database sizes, the largest member's.
#[derive(Clone, Debug, Default)]
pub struct Reading(HashMap<String, f64>);

const DB: &str = "etcd_mvcc_db_total_size_in_bytes";
const DB_IN_USE: &str = "etcd_mvcc_db_total_size_in_use_in_bytes";

impl Reading {
    /// Reads every member's page. Only plain `http://` URLs are read (a TLS etcd's page
    /// wants its client certificate: not fetched).
    pub fn of(urls: &[String]) -> Result<Reading> {
        let mut sum: HashMap<String, f64> = HashMap::new();
        for url in urls {
            for (name, v) in parse(&get_metrics(url)?) {
                let e = sum.entry(name.clone()).or_insert(0.0);
                *e = if name == DB || name == DB_IN_USE {
                    e.max(v)
                } else {
                    *e + v
                };
            }
        }
        Ok(Reading(sum))
    }

    fn get(&self, name: &str) -> f64 {
        self.0.get(name).copied().unwrap_or(0.0)
    }

    /// What changed from `before` to `self`, as the study reports it.
    pub fn since(&self, before: &Reading, car_seconds: f64) -> EtcdFigures {
        let delta = |n: &str| (self.get(n) - before.get(n)).max(0.0);
        let per_car_s = |n: &str| {
            if car_seconds > 0.0 {
                delta(n) / car_seconds
            } else {
                0.0
            }
        };
        EtcdFigures {
            db_bytes: self.get(DB),
            db_in_use_bytes: self.get(DB_IN_USE),
            received_b_per_vehicle_s: per_car_s("etcd_network_client_grpc_received_bytes_total"),
            sent_b_per_vehicle_s: per_car_s("etcd_network_client_grpc_sent_bytes_total"),
            proposals_committed: delta("etcd_server_proposals_committed_total"),
            puts: delta("etcd_mvcc_put_total"),
            ranges: delta("etcd_mvcc_range_total"),
        }
    }
}

/// etcd's own account of one count's run.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct EtcdFigures {
    /// Database file size after the run, bytes.
    pub db_bytes: f64,
    /// Of it, in use.
    pub db_in_use_bytes: f64,
    /// gRPC bytes etcd received from clients, per vehicle per second (requests with their
    /// framing: more than the keys and values counted at the client).
    pub received_b_per_vehicle_s: f64,
    /// gRPC bytes etcd sent to clients, the same way (answers and watch events).
    pub sent_b_per_vehicle_s: f64,
    /// Raft proposals committed.
    pub proposals_committed: f64,
    /// Keys its store put (each block a lease change writes, each state).
    pub puts: f64,
    /// Range reads.
    pub ranges: f64,
}

/// Metric name (labels dropped) and value, one per sample line.
fn parse(page: &str) -> impl Iterator<Item = (String, f64)> + '_ {
    page.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .filter_map(|l| {
            let (name_labels, value) = l.rsplit_once(' ')?;
            let name = name_labels.split('{').next()?.trim();
            Some((name.to_string(), value.trim().parse::<f64>().ok()?))
        })
}

/// `GET /metrics` from the etcd at client URL `url` (HTTP/1.0, the whole answer, 5 s).
fn get_metrics(url: &str) -> Result<String> {
    let Some(host) = url.strip_prefix("http://") else {
        bail!("etcd metrics are read over plain HTTP only, not from {url}");
    };
    let host = host.trim_end_matches('/');
    let addr = std::net::ToSocketAddrs::to_socket_addrs(host)
        .with_context(|| format!("etcd metrics: resolving {host}"))?
        .next()
        .with_context(|| format!("etcd metrics: no address for {host}"))?;
    let timeout = Duration::from_secs(5);
    let mut c = std::net::TcpStream::connect_timeout(&addr, timeout)
        .with_context(|| format!("etcd metrics: connecting to {host}"))?;
    c.set_read_timeout(Some(timeout))?;
    c.set_write_timeout(Some(timeout))?;
    write!(c, "GET /metrics HTTP/1.0\r\nHost: {host}\r\n\r\n")?;
    let mut answer = String::new();
    c.take(MAX_PAGE)
        .read_to_string(&mut answer)
        .with_context(|| format!("etcd metrics: reading from {host}"))?;
    let (head, body) = answer
        .split_once("\r\n\r\n")
        .with_context(|| format!("etcd metrics: no HTTP answer from {host}"))?;
    if !head.starts_with("HTTP/1.") || head.split(' ').nth(1).is_none_or(|c| c != "200") {
        bail!(
            "etcd metrics: {host} answered {}",
            head.lines().next().unwrap_or("")
        );
    }
    Ok(body.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_summed_over_labels_and_comments_skipped() {
        let page = "# HELP x y\n# TYPE x counter\netcd_mvcc_put_total 7\netcd_network_client_grpc_sent_bytes_total{type=\"a\"} 10\netcd_network_client_grpc_sent_bytes_total{type=\"b\"} 5\nbroken\n";
        let mut r = Reading::default();
        for (n, v) in parse(page) {
            *r.0.entry(n).or_insert(0.0) += v;
        }
        assert_eq!(r.get("etcd_mvcc_put_total"), 7.0);
        assert_eq!(r.get("etcd_network_client_grpc_sent_bytes_total"), 15.0);
        let f = r.since(&Reading::default(), 5.0);
        assert_eq!(f.sent_b_per_vehicle_s, 3.0);
        assert_eq!(f.puts, 0.0 + 7.0);
    }

    #[test]
    fn only_plain_http_is_read() {
        assert!(get_metrics("https://127.0.0.1:2379").is_err());
    }
}
