//! `atoc certs`: a certificate authority, one certificate per service, and the router's
//! access control for them (docs/security.md). Everything is made here, with no network access.
//!
//! Keys are ECDSA P-256 (rcgen's default), PKCS#8 PEM. Every certificate's common name is its
//! principal's ([`Principal::common_name`]), which the router's access control names as
//! subject; the router's certificate has the host names and addresses clients connect to as
//! subject alternative names (TLS checks them).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use atoc_protocol::{Keys, Principal};
use clap::Args;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

#[derive(Args, Debug, Clone)]
pub struct CertsArgs {
    /// Directory to write into (created).
    #[arg(long)]
    pub out: PathBuf,
    /// World whose keys the access control grants.
    #[arg(long, env = "ATOC_WORLD", default_value = atoc_protocol::DEFAULT_WORLD)]
    pub world: String,
    /// Robots, one agent certificate each (`agent.<robot>`).
    #[arg(long, value_delimiter = ',', default_value = "ugv0")]
    pub robots: Vec<String>,
    /// Compute nodes as NODE:CAMERA, one certificate each (`compute-node.<node>`).
    #[arg(long, value_delimiter = ',', default_value = "node0:cam0")]
    pub nodes: Vec<String>,
    /// Observers, read-only (`observer.<name>`): `atoc echo`, `list`, `record`, healthchecks.
    #[arg(long, value_delimiter = ',', default_value = "observer")]
    pub observers: Vec<String>,
    /// Names and addresses clients reach the router by (its certificate's alternative names).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "localhost,127.0.0.1,router"
    )]
    pub router_names: Vec<String>,
    /// Days the certificates are valid from today.
    #[arg(long, default_value_t = 365)]
    pub days: u32,
    /// Do nothing when DIR already has a CA (compose runs this at every `up`).
    #[arg(long)]
    pub if_missing: bool,
}

/// Who gets a certificate, and where the router is reached.
#[derive(Debug, Clone)]
pub struct Roster {
    pub keys: Keys,
    pub principals: Vec<Principal>,
    pub router_names: Vec<String>,
}

impl CertsArgs {
    pub fn roster(&self) -> anyhow::Result<Roster> {
        let keys = Keys::new(&self.world).context("world id")?;
        let mut principals = vec![Principal::WorldSim];
        let named = |kind: &str, v: &str| -> anyhow::Result<Principal> {
            format!("{kind}.{v}")
                .parse()
                .with_context(|| format!("{kind} {v:?}"))
        };
        for n in &self.nodes {
            principals.push(named("compute-node", n)?);
        }
        for r in &self.robots {
            principals.push(named("agent", r)?);
        }
        for o in &self.observers {
            principals.push(named("observer", o)?);
        }
        let mut seen = std::collections::BTreeSet::new();
        for p in &principals {
            if !seen.insert(p.common_name()) {
                bail!("{} is named twice", p.common_name());
            }
        }
        Ok(Roster {
            keys,
            principals,
            router_names: self.router_names.clone(),
        })
    }
}

/// The civil date (proleptic Gregorian) `days` after 1970-01-01 (H. Hinnant's algorithm).
pub fn civil_from_days(days: i64) -> (i32, u8, u8) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y as i32, m, d)
}

fn validity(params: &mut CertificateParams, today_days: i64, days: u32) {
    // From yesterday: a peer whose clock is a little behind still accepts it.
    let (y, m, d) = civil_from_days(today_days - 1);
    params.not_before = rcgen::date_time_ymd(y, m, d);
    let (y, m, d) = civil_from_days(today_days + i64::from(days));
    params.not_after = rcgen::date_time_ymd(y, m, d);
}

fn leaf(
    cn: &str,
    alt_names: Vec<String>,
    today_days: i64,
    days: u32,
) -> anyhow::Result<CertificateParams> {
    let mut p = CertificateParams::new(alt_names).with_context(|| format!("names of {cn}"))?;
    p.distinguished_name.push(DnType::CommonName, cn);
    p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    p.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    p.use_authority_key_identifier_extension = true;
    validity(&mut p, today_days, days);
    Ok(p)
}

/// The CA, certificate and key of `stem` (a common name, or `router`) in an `atoc certs`
/// directory.
pub fn files(dir: &Path, stem: &str) -> [PathBuf; 3] {
    [
        dir.join("ca.pem"),
        dir.join(format!("{stem}.pem")),
        dir.join(format!("{stem}.key")),
    ]
}

/// [`files`] as the flags every binary takes: `--tls-ca`, `--tls-cert`, `--tls-key`.
pub fn flags(dir: &Path, stem: &str) -> Vec<String> {
    let [ca, cert, key] = files(dir, stem).map(|p| p.display().to_string());
    [
        "--tls-ca".into(),
        ca,
        "--tls-cert".into(),
        cert,
        "--tls-key".into(),
        key,
    ]
    .into()
}

/// Writes `path`, readable by its owner only when it is a key.
fn write(path: &Path, text: &str, secret: bool) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    if secret {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
            .with_context(|| format!("permissions of {}", path.display()))?;
    }
    Ok(())
}

/// The files [`issue`] writes for `roster`, in order.
pub fn file_names(roster: &Roster) -> Vec<String> {
    let mut names = vec!["ca.pem".to_owned(), "ca.key".to_owned()];
    let stems = std::iter::once("router".to_owned())
        .chain(roster.principals.iter().map(Principal::common_name));
    for stem in stems {
        names.push(format!("{stem}.pem"));
        names.push(format!("{stem}.key"));
    }
    names.push("acl.json5".to_owned());
    names
}

/// Makes the CA, the router's and every principal's certificate, and the router's access
/// control, into `dir`. `today_days` is today as days since 1970-01-01.
pub fn issue(
    dir: &Path,
    roster: &Roster,
    today_days: i64,
    days: u32,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = Vec::new();
    let mut put = |name: &str, text: &str, secret: bool| -> anyhow::Result<()> {
        let path = dir.join(name);
        write(&path, text, secret)?;
        written.push(path);
        Ok(())
    };
    let ca_key = KeyPair::generate().context("CA key")?;
    let mut ca = CertificateParams::default();
    ca.distinguished_name.push(
        DnType::CommonName,
        format!("atoc CA ({})", roster.keys.world()),
    );
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    validity(&mut ca, today_days, days);
    let ca_cert = ca.self_signed(&ca_key).context("CA certificate")?;
    put("ca.pem", &ca_cert.pem(), false)?;
    put("ca.key", &ca_key.serialize_pem(), true)?;
    let issuer = Issuer::new(ca, ca_key);
    // Each file is named by its certificate's common name.
    let mut sign = |cn: &str, names: Vec<String>| -> anyhow::Result<()> {
        let key = KeyPair::generate().with_context(|| format!("key of {cn}"))?;
        let cert = leaf(cn, names, today_days, days)?
            .signed_by(&key, &issuer)
            .with_context(|| format!("certificate of {cn}"))?;
        put(&format!("{cn}.pem"), &cert.pem(), false)?;
        put(&format!("{cn}.key"), &key.serialize_pem(), true)
    };
    sign("router", roster.router_names.clone())?;
    for p in &roster.principals {
        let cn = p.common_name();
        sign(&cn, vec![cn.clone()])?;
    }
    let acl = atoc_bus::acl::access_control(&roster.keys, &roster.principals);
    let text = serde_json::to_string_pretty(&acl).context("access control")?;
    put("acl.json5", &text, false)?;
    Ok(written)
}

/// Days since 1970-01-01 of the system clock.
pub fn today_days() -> anyhow::Result<i64> {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .context("system clock before 1970")?
        .as_secs();
    Ok((s / 86_400) as i64)
}

pub fn run(args: &CertsArgs) -> anyhow::Result<()> {
    let roster = args.roster()?;
    if args.if_missing && args.out.join("ca.pem").exists() {
        println!("{}: has a CA already, nothing written", args.out.display());
        return Ok(());
    }
    if let Some(f) = file_names(&roster)
        .iter()
        .map(|n| args.out.join(n))
        .find(|p| p.exists())
    {
        bail!("{} exists: remove it (or use another --out)", f.display());
    }
    let written = issue(&args.out, &roster, today_days()?, args.days)?;
    for p in &written {
        println!("{}", p.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        certs: CertsArgs,
    }

    fn args(extra: &[&str]) -> CertsArgs {
        let mut argv = vec!["certs", "--out", "/nonexistent"];
        argv.extend(extra);
        Cli::try_parse_from(argv).unwrap().certs
    }

    #[test]
    fn civil_dates_match_known_days() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(19_723), (2024, 1, 1));
        assert_eq!(civil_from_days(20_805), (2026, 12, 18));
        // Every day follows the one before it.
        let mut prev = civil_from_days(-800);
        for d in -799..40_000 {
            let cur = civil_from_days(d);
            let next_day = (prev.0, prev.1, prev.2 + 1);
            let next_month = (prev.0, prev.1 + 1, 1);
            let next_year = (prev.0 + 1, 1, 1);
            assert!(
                cur == next_day || cur == next_month || cur == next_year,
                "{prev:?} -> {cur:?}"
            );
            prev = cur;
        }
    }

    #[test]
    fn the_roster_names_every_service_once() {
        let r = args(&["--robots", "a,b", "--nodes", "n0:c0", "--observers", "o"])
            .roster()
            .unwrap();
        let names: Vec<String> = r.principals.iter().map(Principal::common_name).collect();
        assert_eq!(
            names,
            [
                "world-sim",
                "compute-node.n0",
                "agent.a",
                "agent.b",
                "observer.o"
            ]
        );
        assert!(args(&["--robots", "a,a"]).roster().is_err());
        assert!(
            args(&["--nodes", "n0"]).roster().is_err(),
            "a node needs its camera"
        );
        assert!(args(&["--robots", "a/b"]).roster().is_err());
        assert!(args(&["--world", "w*"]).roster().is_err());
    }

    #[test]
    fn issue_writes_every_file_and_keeps_keys_private() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("atoc-certs-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let roster = args(&[]).roster().unwrap();
        let written = issue(&dir, &roster, 20_805, 30).unwrap();
        let names: Vec<String> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, file_names(&roster));
        for p in &written {
            let text = std::fs::read_to_string(p).unwrap();
            let mode = std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
            if p.extension().is_some_and(|e| e == "key") {
                assert!(text.starts_with("-----BEGIN PRIVATE KEY-----"), "{p:?}");
                assert_eq!(mode, 0o600, "{p:?}");
            } else if p.extension().is_some_and(|e| e == "pem") {
                assert!(text.starts_with("-----BEGIN CERTIFICATE-----"), "{p:?}");
            }
        }
        let acl: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("acl.json5")).unwrap()).unwrap();
        assert_eq!(acl["default_permission"], "deny");
        assert_eq!(
            acl["subjects"].as_array().unwrap().len(),
            roster.principals.len()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
