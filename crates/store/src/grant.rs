//! Users and roles for one intersection's cars in an etcd with authentication on: each
//! car may write only its own state and surroundings (and the lease table, which every
//! car's decision rewrites), the intersection everything under the prefix, and nobody
//! else anything.
//!
//! Per prefix `P`:
//! - role `leaseway-intersection`: read and write `P/` (the clock, the intersection, the
//!   traffic, the lease table, every car's keys); user `intersection`;
//! - role `leaseway-car-ID`: read `P/`, write `P/car/ID/` and `P/lease/`; user `car-ID`.
//!
//! A car's own agent is then the only writer of what that car says about itself, and no
//! car can move the intersection's clock, its frame or its traffic. The lease table stays
//! writable by every car: a car's decision postpones other cars' leases in its way.

use crate::etcd::{options, Access, Credentials};
use crate::StoreError;
use etcd_client::{Client, Permission};

/// The users made, with their new passwords (shown by `Debug` without them).
pub struct Granted {
    /// `root`'s, when authentication was off and this turned it on.
    pub root: Option<Credentials>,
    /// The intersection's user.
    pub intersection: Credentials,
    /// Each car's user, in the order asked.
    pub cars: Vec<Credentials>,
}

impl std::fmt::Debug for Granted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let users: Vec<&str> = self.cars.iter().map(|c| c.user.as_str()).collect();
        write!(
            f,
            "Granted(root: {}, intersection, cars: {users:?}; passwords hidden)",
            self.root.is_some()
        )
    }
}

/// The etcd user of car `id`.
pub fn car_user(id: &str) -> String {
    format!("car-{id}")
}

/// The etcd role of car `id`'s user.
fn car_role(id: &str) -> String {
    format!("leaseway-{}", car_user(id))
}

/// A fresh password: 32 random bytes in hex.
fn password() -> Result<String, StoreError> {
    leaseway_seal::Key::generate()
        .map(|k| k.to_hex())
        .map_err(|e| StoreError::Unavailable {
            endpoint: "the system's random source".into(),
            why: e.to_string(),
        })
}

/// Where the new passwords go. Each is staged before etcd is told it, so that one that
/// cannot be kept is never set (a root password set and lost would lock everyone out),
/// and kept for good only once etcd has it, so that one etcd refused never replaces the
/// password that still holds.
pub trait Passwords {
    /// Holds `c` aside (e.g. in `USER.password.new`).
    fn stage(&mut self, c: &Credentials) -> Result<(), String>;
    /// etcd has `user`'s staged password: it is the one now.
    fn keep(&mut self, user: &str) -> Result<(), String>;
}

/// Makes (or, when they exist, gives new passwords to) the intersection's user and each
/// car's, with the roles above, in the etcd at `endpoints`. `admin` is root's access when
/// authentication is on; without a user, authentication must be off, and it is turned
/// on with a new `root` (its password in the answer). Each password goes through
/// `passwords` (see [`Passwords`]).
pub fn grant(
    rt: &tokio::runtime::Runtime,
    endpoints: &[String],
    admin: &Access,
    prefix: &str,
    cars: &[String],
    passwords: &mut dyn Passwords,
) -> Result<Granted, StoreError> {
    let prefix = prefix.trim_end_matches('/');
    rt.block_on(async {
        let mut c = Client::connect(endpoints, Some(options(admin)))
            .await
            .map_err(|e| failed(endpoints, "connecting", e))?;
        let root = match admin.user {
            Some(_) => None,
            None => Some(user(&mut c, endpoints, "root", &["root"], passwords).await?),
        };
        let everything = format!("{prefix}/");
        role(
            &mut c,
            endpoints,
            "leaseway-intersection",
            vec![Permission::read_write(everything.clone()).with_prefix()],
        )
        .await?;
        let intersection = user(
            &mut c,
            endpoints,
            "intersection",
            &["leaseway-intersection"],
            passwords,
        )
        .await?;
        let mut granted = Vec::with_capacity(cars.len());
        for id in cars {
            let name = car_role(id);
            role(
                &mut c,
                endpoints,
                &name,
                vec![
                    Permission::read(everything.clone()).with_prefix(),
                    Permission::read_write(format!("{prefix}/car/{id}/")).with_prefix(),
                    Permission::read_write(format!("{prefix}/lease/")).with_prefix(),
                ],
            )
            .await?;
            granted.push(
                user(
                    &mut c,
                    endpoints,
                    &car_user(id),
                    &[name.as_str()],
                    passwords,
                )
                .await?,
            );
        }
        if root.is_some() {
            c.auth_enable()
                .await
                .map_err(|e| failed(endpoints, "turning authentication on", e))?;
        }
        Ok(Granted {
            root,
            intersection,
            cars: granted,
        })
    })
}

/// What [`revoke`] did for one car.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Revoked {
    /// Its user and role were removed.
    Removed,
    /// It had neither (never granted, or revoked before).
    Absent,
}

/// Takes each car's user and role away, as root (`admin`): from its next request on, its
/// agent is refused, whatever connection it holds (etcd drops a deleted user's tokens).
/// A car that has neither is `Absent`, not an error, so that revoking again is harmless.
pub fn revoke(
    rt: &tokio::runtime::Runtime,
    endpoints: &[String],
    admin: &Access,
    cars: &[String],
) -> Result<Vec<Revoked>, StoreError> {
    rt.block_on(async {
        let mut c = Client::connect(endpoints, Some(options(admin)))
            .await
            .map_err(|e| failed(endpoints, "connecting", e))?;
        let mut out = Vec::with_capacity(cars.len());
        for id in cars {
            let (user, role) = (car_user(id), car_role(id));
            let had_user = gone(c.user_delete(user.as_str()).await, endpoints, &user)?;
            let had_role = gone(c.role_delete(role.as_str()).await, endpoints, &role)?;
            out.push(if had_user || had_role {
                Revoked::Removed
            } else {
                Revoked::Absent
            });
        }
        Ok(out)
    })
}

/// Whether a delete removed something: `false` where there was nothing to remove.
fn gone<T>(
    r: Result<T, etcd_client::Error>,
    endpoints: &[String],
    name: &str,
) -> Result<bool, StoreError> {
    match r {
        Ok(_) => Ok(true),
        Err(e) if e.to_string().contains("not found") => Ok(false),
        Err(e) => Err(failed(endpoints, &format!("removing {name}"), e)),
    }
}

fn failed(endpoints: &[String], what: &str, e: etcd_client::Error) -> StoreError {
    let why = format!("{what}: {e}");
    if crate::etcd::refused(&e) {
        StoreError::Refused {
            endpoint: endpoints.join(","),
            why,
        }
    } else {
        StoreError::Unavailable {
            endpoint: endpoints.join(","),
            why,
        }
    }
}

/// Whether `e` says the user or role is there already.
fn exists(e: &etcd_client::Error) -> bool {
    e.to_string().contains("already exists")
}

/// Role `name` with `perms` (added to what it has, when it exists).
async fn role(
    c: &mut Client,
    endpoints: &[String],
    name: &str,
    perms: Vec<Permission>,
) -> Result<(), StoreError> {
    let at = |what: &str, e| failed(endpoints, &format!("{what} role {name}"), e);
    match c.role_add(name).await {
        Ok(_) => {}
        Err(e) if exists(&e) => {}
        Err(e) => return Err(at("adding", e)),
    }
    for p in perms {
        c.role_grant_permission(name, p)
            .await
            .map_err(|e| at("granting", e))?;
    }
    Ok(())
}

/// User `name` with a new password (staged first, kept once etcd has it) and `roles`.
async fn user(
    c: &mut Client,
    endpoints: &[String],
    name: &str,
    roles: &[&str],
    passwords: &mut dyn Passwords,
) -> Result<Credentials, StoreError> {
    let at = |what: &str, e| failed(endpoints, &format!("{what} user {name}"), e);
    let pw = password()?;
    let new = Credentials {
        user: name.to_string(),
        password: pw.clone(),
    };
    let kept = |why| StoreError::Unavailable {
        endpoint: format!("where {name}'s password goes"),
        why,
    };
    passwords.stage(&new).map_err(kept)?;
    match c.user_add(name, pw.clone(), None).await {
        Ok(_) => {}
        Err(e) if exists(&e) => {
            c.user_change_password(name, pw.clone())
                .await
                .map_err(|e| at("changing the password of", e))?;
        }
        Err(e) => return Err(at("adding", e)),
    }
    passwords.keep(name).map_err(kept)?;
    for r in roles {
        c.user_grant_role(name, *r)
            .await
            .map_err(|e| at("granting a role to", e))?;
    }
    Ok(new)
}
