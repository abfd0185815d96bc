//! An SROS2 keystore, made without ROS: what `ros2 security create_keystore` and
//! `create_enclave` write, with OpenSSL (the library RustDDS's security plugins use).
//!
//! ```text
//! DIR/public/ca.cert.pem            the keystore's CA (ECDSA P-256, self-signed)
//! DIR/public/{identity,permissions}_ca.cert.pem   the same CA in both roles (symlinks)
//! DIR/private/ca.key.pem            its key (and the two role names, symlinks)
//! DIR/enclaves/governance.{xml,p7s} the domain's rules, signed by the CA
//! DIR/enclaves/<enclave>/{cert.pem,key.pem,permissions.{xml,p7s},governance.p7s,
//!                         identity_ca.cert.pem,permissions_ca.cert.pem}
//! ```
//!
//! Governance: no unauthenticated participant joins; discovery and liveliness are encrypted, and
//! every RTPS message as a whole (`rtps_protection_kind` ENCRYPT: AES-GCM with the sending
//! participant's key, a MAC per receiving participant); read and write access control on every
//! topic. The per-endpoint protections of SROS2's default governance (`metadata_protection_kind`,
//! `data_protection_kind` ENCRYPT) are NONE: RustDDS 0.15.1 breaks a study with either
//! (RELIABILITY.md, "A secured graph"): it cannot decrypt a payload whose length is not a
//! multiple of 4 (`decode_serialized_payload`, security/cryptographic/cryptographic_builtin/
//! crypto_transform.rs:788, cuts the CryptoFooter off the padded end), and it gives a local
//! endpoint one crypto handle per remote *participant* (crypto_key_factory.rs:23), so a writer
//! matched with two readers of one participant (the nodes of a container) cannot encode for the
//! second and sends to neither. What that gives up: the per-endpoint keys that keep a
//! participant of the keystore which may not read a topic from decrypting its samples were it
//! sent them; access control already keeps its readers from being matched.
//!
//! Permissions of an enclave: its subject (`CN=<enclave>`) may join every domain and
//! publish and subscribe what its [`Grant`] lists, nothing else (`<default>DENY</default>`):
//! the caller says which topics a node uses (`turbine_nodes::plugins` knows them per node).

use std::path::{Path, PathBuf};

use openssl::asn1::Asn1Time;
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::extension::{BasicConstraints, KeyUsage};
use openssl::x509::{X509, X509Name, X509NameBuilder};
use thiserror::Error;

use super::enclave_dir;
pub use super::grant::Grant;

/// Validity of the certificates made here.
const VALID_DAYS: u32 = 3650;

/// Why a keystore or enclave could not be made.
#[derive(Debug, Error)]
pub enum KeystoreError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// OpenSSL refused.
    #[error("{what}: {source}")]
    Crypto {
        /// What was being made.
        what: String,
        /// Why.
        #[source]
        source: openssl::error::ErrorStack,
    },
    /// The directory already holds a keystore: its CA key is not overwritten.
    #[error("{0} already holds a keystore (public/ca.cert.pem): not overwritten")]
    Exists(PathBuf),
    /// No keystore where one is needed.
    #[error(
        "{0} is not a keystore (no public/ca.cert.pem; create one with `turbine security create-keystore`)"
    )]
    NotAKeystore(PathBuf),
    /// A bad enclave name.
    #[error(transparent)]
    Enclave(#[from] super::SecurityError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> KeystoreError + '_ {
    move |source| KeystoreError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn crypto(what: &str) -> impl FnOnce(openssl::error::ErrorStack) -> KeystoreError + '_ {
    move |source| KeystoreError::Crypto {
        what: what.to_string(),
        source,
    }
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), KeystoreError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io(parent))?;
    }
    std::fs::write(path, bytes).map_err(io(path))
}

fn read(path: &Path) -> Result<Vec<u8>, KeystoreError> {
    std::fs::read(path).map_err(io(path))
}

fn new_key() -> Result<PKey<Private>, KeystoreError> {
    let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1).map_err(crypto("P-256"))?;
    let ec = EcKey::generate(&group).map_err(crypto("an ECDSA key"))?;
    PKey::from_ec_key(ec).map_err(crypto("an ECDSA key"))
}

fn name(common_name: &str) -> Result<X509Name, KeystoreError> {
    let mut n = X509NameBuilder::new().map_err(crypto("a name"))?;
    n.append_entry_by_nid(Nid::COMMONNAME, common_name)
        .map_err(crypto("a name"))?;
    Ok(n.build())
}

/// A certificate for `subject`'s `key`, signed by `issuer` (self-signed when `None`).
fn certificate(
    subject: &str,
    key: &PKey<Private>,
    issuer: Option<(&X509, &PKey<Private>)>,
) -> Result<X509, KeystoreError> {
    let what = format!("the certificate of {subject}");
    let c = || crypto(&what);
    let mut b = X509::builder().map_err(c())?;
    b.set_version(2).map_err(c())?;
    let mut serial = BigNum::new().map_err(c())?;
    serial.rand(64, MsbOption::MAYBE_ZERO, false).map_err(c())?;
    let serial = serial.to_asn1_integer().map_err(c())?;
    b.set_serial_number(&serial).map_err(c())?;
    let subject_name = name(subject)?;
    b.set_subject_name(&subject_name).map_err(c())?;
    b.set_pubkey(key).map_err(c())?;
    let (from, to) = (
        Asn1Time::days_from_now(0).map_err(c())?,
        Asn1Time::days_from_now(VALID_DAYS).map_err(c())?,
    );
    b.set_not_before(&from).map_err(c())?;
    b.set_not_after(&to).map_err(c())?;
    match issuer {
        None => {
            b.set_issuer_name(&subject_name).map_err(c())?;
            b.append_extension(
                BasicConstraints::new()
                    .critical()
                    .ca()
                    .build()
                    .map_err(c())?,
            )
            .map_err(c())?;
            b.append_extension(
                KeyUsage::new()
                    .critical()
                    .key_cert_sign()
                    .crl_sign()
                    .digital_signature()
                    .build()
                    .map_err(c())?,
            )
            .map_err(c())?;
            b.sign(key, MessageDigest::sha256()).map_err(c())?;
        }
        Some((ca, ca_key)) => {
            b.set_issuer_name(ca.subject_name()).map_err(c())?;
            b.append_extension(BasicConstraints::new().critical().build().map_err(c())?)
                .map_err(c())?;
            b.sign(ca_key, MessageDigest::sha256()).map_err(c())?;
        }
    }
    Ok(b.build())
}

/// `document` signed by the CA as S/MIME, as `openssl smime -sign -text` writes it.
fn sign(document: &str, ca: &X509, ca_key: &PKey<Private>) -> Result<Vec<u8>, KeystoreError> {
    let flags = Pkcs7Flags::DETACHED | Pkcs7Flags::TEXT;
    let certs = Stack::new().map_err(crypto("a signature"))?;
    let signed = Pkcs7::sign(ca, ca_key, &certs, document.as_bytes(), flags)
        .map_err(crypto("a signature"))?;
    signed
        .to_smime(document.as_bytes(), flags)
        .map_err(crypto("a signature"))
}

/// The governance document of a keystore.
pub fn governance_xml() -> String {
    r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>232</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>NONE</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    .to_string()
}

fn xml_topics(topics: &[String]) -> String {
    topics
        .iter()
        .map(|t| format!("<topic>{t}</topic>"))
        .collect()
}

/// The permissions document of `enclave`: `grant` on every domain, everything else denied.
pub fn permissions_xml(enclave: &str, grant: &Grant) -> String {
    let mut rule = String::new();
    if !grant.publish.is_empty() {
        rule.push_str(&format!(
            "        <publish><topics>{}</topics></publish>\n",
            xml_topics(&grant.publish)
        ));
    }
    if !grant.subscribe.is_empty() {
        rule.push_str(&format!(
            "        <subscribe><topics>{}</topics></subscribe>\n",
            xml_topics(&grant.subscribe)
        ));
    }
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{enclave}">
      <subject_name>CN={enclave}</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2100-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>232</max></id_range></domains>
{rule}      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#
    )
}

/// Makes a keystore in `dir` (created if need be); refuses to overwrite one.
pub fn create_keystore(dir: &Path) -> Result<(), KeystoreError> {
    let ca_cert = dir.join("public/ca.cert.pem");
    if ca_cert.exists() {
        return Err(KeystoreError::Exists(dir.to_path_buf()));
    }
    let key = new_key()?;
    let cert = certificate("turbine-gamma keystore CA", &key, None)?;
    let key_pem = key
        .private_key_to_pem_pkcs8()
        .map_err(crypto("the CA key"))?;
    write(&dir.join("private/ca.key.pem"), &key_pem)?;
    write(
        &ca_cert,
        &cert.to_pem().map_err(crypto("the CA certificate"))?,
    )?;
    for (folder, file) in [("public", "ca.cert.pem"), ("private", "ca.key.pem")] {
        let ext = file.trim_start_matches("ca");
        for role in ["identity_ca", "permissions_ca"] {
            let link = dir.join(folder).join(format!("{role}{ext}"));
            std::os::unix::fs::symlink(file, &link).map_err(io(&link))?;
        }
    }
    let governance = governance_xml();
    write(&dir.join("enclaves/governance.xml"), governance.as_bytes())?;
    write(
        &dir.join("enclaves/governance.p7s"),
        &sign(&governance, &cert, &key)?,
    )?;
    Ok(())
}

/// Makes the enclave `enclave` (an absolute name, `/turbine/generator_plant`) in the keystore
/// `dir`: its key, its certificate (`CN=<enclave>`), its signed permissions, and copies of the
/// governance and the CA certificates; `grant` is what it may publish and subscribe. An existing
/// enclave is made anew.
pub fn create_enclave(dir: &Path, enclave: &str, grant: &Grant) -> Result<PathBuf, KeystoreError> {
    let ca_cert = dir.join("public/ca.cert.pem");
    if !ca_cert.is_file() {
        return Err(KeystoreError::NotAKeystore(dir.to_path_buf()));
    }
    let out = enclave_dir(dir, enclave)?;
    let ca = X509::from_pem(&read(&ca_cert)?).map_err(crypto("the CA certificate"))?;
    let ca_key_path = dir.join("private/ca.key.pem");
    let ca_key = PKey::private_key_from_pem(&read(&ca_key_path)?).map_err(crypto("the CA key"))?;
    let key = new_key()?;
    let cert = certificate(enclave, &key, Some((&ca, &ca_key)))?;
    write(
        &out.join("key.pem"),
        &key.private_key_to_pem_pkcs8()
            .map_err(crypto("the enclave's key"))?,
    )?;
    write(
        &out.join("cert.pem"),
        &cert.to_pem().map_err(crypto("the enclave's certificate"))?,
    )?;
    let permissions = permissions_xml(enclave, grant);
    write(&out.join("permissions.xml"), permissions.as_bytes())?;
    write(
        &out.join("permissions.p7s"),
        &sign(&permissions, &ca, &ca_key)?,
    )?;
    let ca_pem = read(&ca_cert)?;
    write(&out.join("identity_ca.cert.pem"), &ca_pem)?;
    write(&out.join("permissions_ca.cert.pem"), &ca_pem)?;
    let governance = dir.join("enclaves/governance.p7s");
    write(&out.join("governance.p7s"), &read(&governance)?)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::security::ENCLAVE_FILES;
    use openssl::x509::store::X509StoreBuilder;

    #[test]
    fn an_enclave_has_every_file_signed_by_the_keystore_ca() {
        let dir = tempfile::tempdir().unwrap();
        create_keystore(dir.path()).unwrap();
        assert!(matches!(
            create_keystore(dir.path()),
            Err(KeystoreError::Exists(_))
        ));
        let plant = Grant::node(&["generator_state"], &["wind", "torque_command"]);
        let enclave = create_enclave(dir.path(), "/turbine/generator_plant", &plant).unwrap();
        assert_eq!(enclave, dir.path().join("enclaves/turbine/generator_plant"));
        for f in ENCLAVE_FILES {
            assert!(enclave.join(f).is_file(), "{f}");
        }
        let ca =
            X509::from_pem(&std::fs::read(dir.path().join("public/ca.cert.pem")).unwrap()).unwrap();
        let cert = X509::from_pem(&std::fs::read(enclave.join("cert.pem")).unwrap()).unwrap();
        let cn = cert
            .subject_name()
            .entries_by_nid(Nid::COMMONNAME)
            .next()
            .unwrap();
        assert_eq!(cn.data().to_string().unwrap(), "/turbine/generator_plant");
        assert!(cert.verify(&ca.public_key().unwrap()).unwrap());
        // The signed documents verify against the CA and hold the documents.
        let mut store = X509StoreBuilder::new().unwrap();
        store.add_cert(ca.clone()).unwrap();
        let store = store.build();
        for (p7s, xml) in [
            (
                enclave.join("permissions.p7s"),
                enclave.join("permissions.xml"),
            ),
            (
                enclave.join("governance.p7s"),
                dir.path().join("enclaves/governance.xml"),
            ),
        ] {
            let (signed, content) = Pkcs7::from_smime(&std::fs::read(&p7s).unwrap()).unwrap();
            let mut out = Vec::new();
            signed
                .verify(
                    &Stack::new().unwrap(),
                    &store,
                    content.as_deref(),
                    Some(&mut out),
                    Pkcs7Flags::TEXT,
                )
                .unwrap();
            // S/MIME signs the canonical (CRLF) text.
            let signed_text = String::from_utf8(out).unwrap().replace("\r\n", "\n");
            assert_eq!(
                signed_text,
                std::fs::read_to_string(&xml).unwrap(),
                "{}",
                p7s.display()
            );
        }
        let perms = std::fs::read_to_string(enclave.join("permissions.xml")).unwrap();
        assert!(perms.contains("CN=/turbine/generator_plant"));
        assert!(perms.contains(
            "<subscribe><topics><topic>rt/wind</topic><topic>rt/*/wind</topic><topic>rt/torque_command</topic>"
        ));
        assert!(!perms.contains("<publish><topics><topic>rt/torque_command"));
    }

    #[test]
    fn bad_requests_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = create_enclave(dir.path(), "/a", &Grant::tool()).unwrap_err();
        assert!(e.to_string().contains("is not a keystore"), "{e}");
        create_keystore(dir.path()).unwrap();
        let e = create_enclave(dir.path(), "a/../b", &Grant::tool()).unwrap_err();
        assert!(e.to_string().contains("must be an absolute name"), "{e}");
    }
}
