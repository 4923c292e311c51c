//! Per-car users and roles in a real etcd: each car writes only its own keys and the
//! lease table; the intersection writes everything under the prefix; nobody else anything.

use leaseway_store::grant::{car_user, grant, revoke, Passwords, Revoked};
use leaseway_store::{shared_runtime, Access, EtcdKv, EtcdServer, Guard, Kv, StoreError};

fn as_user(url: &str, c: &leaseway_store::Credentials) -> EtcdKv {
    let access = Access {
        user: Some(c.clone()),
        tls: None,
    };
    EtcdKv::connect_as(shared_runtime().unwrap(), &[url.to_string()], access).unwrap()
}

/// Which users' passwords were staged and kept; `full`: none can be staged.
#[derive(Default)]
struct Kept {
    staged: Vec<String>,
    kept: Vec<String>,
    full: bool,
}

impl Passwords for Kept {
    fn stage(&mut self, c: &leaseway_store::Credentials) -> Result<(), String> {
        if self.full {
            return Err("disk full".into());
        }
        self.staged.push(c.user.clone());
        Ok(())
    }
    fn keep(&mut self, user: &str) -> Result<(), String> {
        self.kept.push(user.to_string());
        Ok(())
    }
}

fn refused<T: std::fmt::Debug>(r: Result<T, StoreError>) -> bool {
    matches!(r, Err(StoreError::Refused { .. }))
}

#[test]
fn each_car_writes_only_its_own_keys_and_the_lease_table() {
    let etcd = EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let urls = [etcd.client_url.clone()];
    let rt = tokio::runtime::Runtime::new().unwrap();
    let cars = ["a".to_string(), "b".to_string()];
    let mut kept = Kept::default();
    let g = grant(&rt, &urls, &Access::default(), "/lw", &cars, &mut kept).unwrap();
    assert_eq!(kept.kept, ["root", "intersection", "car-a", "car-b"]);
    assert_eq!(kept.staged, kept.kept);
    assert!(!format!("{g:?}").contains(&g.cars[0].password), "{g:?}");
    assert_eq!(g.cars[0].user, car_user("a"));
    let root = g
        .root
        .clone()
        .expect("authentication was off: a root was made");

    let a = as_user(&etcd.client_url, &g.cars[0]);
    a.put("/lw/car/a/state", b"{}").unwrap();
    a.put("/lw/car/a/surrounding/p1", b"{}").unwrap();
    let lease = "/lw/lease/lab/g0_0".to_string();
    assert!(a
        .txn(
            &[Guard::Absent(lease.clone())],
            &[(lease.clone(), b"[]".to_vec())]
        )
        .unwrap()
        .is_some());
    // It reads everything under the prefix, and writes nothing of anyone else's.
    assert!(a.get_prefix("/lw/").unwrap().0.len() >= 3);
    assert!(refused(a.put("/lw/car/b/state", b"{}")));
    assert!(refused(a.put("/lw/clock", b"{}")));
    assert!(refused(a.put("/lw/traffic", b"{}")));
    assert!(refused(a.put("/elsewhere", b"{}")));

    let ix = as_user(&etcd.client_url, &g.intersection);
    ix.put("/lw/clock", b"{}").unwrap();
    ix.put("/lw/car/b/frame", b"{}").unwrap();
    assert!(refused(ix.put("/elsewhere", b"{}")));

    // Anyone without a user is refused.
    let anonymous = EtcdKv::connect(shared_runtime().unwrap(), &urls).unwrap();
    assert!(refused(anonymous.get_prefix("/lw/")));

    // Granted again, as root, with authentication on: new passwords, the old ones refused.
    let admin = Access {
        user: Some(root),
        tls: None,
    };
    // Without root now: refused, and the password staged for root never kept.
    let mut refused_kept = Kept::default();
    assert!(grant(
        &rt,
        &urls,
        &Access::default(),
        "/lw",
        &cars,
        &mut refused_kept
    )
    .is_err());
    assert!(refused_kept.kept.is_empty(), "{:?}", refused_kept.kept);
    let again = grant(&rt, &urls, &admin, "/lw", &cars[..1], &mut Kept::default()).unwrap();
    assert!(again.root.is_none());
    let old = Access {
        user: Some(g.cars[0].clone()),
        tls: None,
    };
    assert!(
        EtcdKv::connect_as(shared_runtime().unwrap(), &urls, old.clone())
            .and_then(|kv| kv.get_prefix("/lw/").map(|_| ()))
            .is_err(),
        "the old password still works"
    );
    as_user(&etcd.client_url, &again.cars[0])
        .put("/lw/car/a/state", b"{}")
        .unwrap();
}

#[test]
fn a_password_that_cannot_be_kept_is_never_set() {
    let etcd = EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let urls = [etcd.client_url.clone()];
    let rt = tokio::runtime::Runtime::new().unwrap();
    // Keeping root's password fails: nothing is changed, authentication stays off.
    let mut full = Kept {
        full: true,
        ..Kept::default()
    };
    let e = grant(
        &rt,
        &urls,
        &Access::default(),
        "/lw",
        &["a".into()],
        &mut full,
    );
    assert!(e.unwrap_err().to_string().contains("disk full"));
    let anonymous = EtcdKv::connect(shared_runtime().unwrap(), &urls).unwrap();
    anonymous.put("/lw/car/a/state", b"{}").unwrap();
}

#[test]
fn a_revoked_car_is_refused_on_the_connection_it_holds_and_the_others_are_not() {
    let etcd = EtcdServer::start().expect("etcd (scripts/setup.sh)");
    let urls = [etcd.client_url.clone()];
    let rt = tokio::runtime::Runtime::new().unwrap();
    let cars = ["a".to_string(), "b".to_string()];
    let g = grant(
        &rt,
        &urls,
        &Access::default(),
        "/lw",
        &cars,
        &mut Kept::default(),
    )
    .unwrap();
    let root = Access {
        user: g.root.clone(),
        tls: None,
    };
    let a = as_user(&etcd.client_url, &g.cars[0]);
    let b = as_user(&etcd.client_url, &g.cars[1]);
    a.put("/lw/car/a/state", b"{}").unwrap();
    b.put("/lw/car/b/state", b"{}").unwrap();

    // Only root may revoke.
    assert!(refused(revoke(&rt, &urls, &Access::default(), &cars[..1])));
    a.put("/lw/car/a/state", b"{}").unwrap();

    let done = revoke(&rt, &urls, &root, &cars[..1]).unwrap();
    assert_eq!(done, [Revoked::Removed]);
    // The connection car a already holds is refused from its next request on, and a new
    // one cannot be made; car b goes on.
    assert!(refused(a.put("/lw/car/a/state", b"{}")));
    assert!(EtcdKv::connect_as(
        shared_runtime().unwrap(),
        &urls,
        Access {
            user: Some(g.cars[0].clone()),
            tls: None
        }
    )
    .and_then(|kv| kv.get_prefix("/lw/").map(|_| ()))
    .is_err());
    b.put("/lw/car/b/state", b"{}").unwrap();

    // Again, and a car never granted: nothing to remove, no error.
    let again = revoke(&rt, &urls, &root, &["a".to_string(), "z".to_string()]).unwrap();
    assert_eq!(again, [Revoked::Absent, Revoked::Absent]);
}
