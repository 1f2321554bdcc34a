#!/usr/bin/env bash
# A test CA and DDS Security enclaves for slew's nodes (issue 15):
#
#   bash tests/net/make_enclaves.sh OUT NAME... [--stranger NAME]
#
# writes OUT/ca/ (the CA keys and the signed documents' sources) and, for each NAME, the enclave
# OUT/NAME/ that `[dds.security] enclave` names: identity_ca.cert.pem, cert.pem (CN=NAME),
# key.pem, permissions_ca.cert.pem, governance.p7s, permissions.p7s (the ROS 2 / SROS2 file
# names). What RustDDS 0.15.1 accepts (its security/ sources): EC P-256 keys, the private key as
# unencrypted PKCS#8 PEM, documents signed by ECDSA as clear-text S/MIME (`openssl smime -sign
# -text`, not DER), permission subjects in RFC 4514 order (CN=...,O=..., the reverse of
# openssl's -subj).
#
# Governance: no unauthenticated participant joins; discovery, liveliness, RTPS messages and
# the submessages of every topic encrypted (metadata_protection_kind ENCRYPT). The payload is
# not encrypted a second time (data_protection_kind NONE): with it, a RustDDS 0.15.1 reader
# sometimes never decrypts a writer's samples (docs/hosts.md). Permissions: every NAME may use
# every topic of domains 0..230. The --stranger's enclave is authenticated by the same CA but
# granted only ros2-client's own topics and rt/stranger/*, and given a lax governance (no
# topic access-controlled), so that its own stack creates any endpoint and what keeps it out
# are the others' checks of its permissions. A test CA: its keys are not protected; never use
# it for a real installation.
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: make_enclaves.sh OUT NAME..." >&2
    exit 2
fi
OUT="$1"
shift
names=()
stranger=""
while [[ $# -gt 0 ]]; do
    case "$1" in
        --stranger) stranger="$2"; shift 2 ;;
        *) names+=("$1"); shift ;;
    esac
done
CA="$OUT/ca"
rm -rf "$OUT"
mkdir -p "$CA"
DAYS=3650
q() { "$@" > /dev/null 2>&1 || { echo "make_enclaves.sh: failed: $*" >&2; exit 1; }; }

q openssl ecparam -name prime256v1 -out "$CA/ec.pem"
for c in identity permissions; do
    q openssl req -x509 -newkey param:"$CA/ec.pem" -nodes -sha256 -days $DAYS \
        -keyout "$CA/${c}_ca.key.pem" -out "$CA/${c}_ca.cert.pem" \
        -subj "/O=slew test/CN=slew test $c CA"
done
sign() { # sign IN.xml OUT.p7s: clear-signed S/MIME by the permissions CA
    q openssl smime -sign -text -in "$1" -out "$2" \
        -signer "$CA/permissions_ca.cert.pem" -inkey "$CA/permissions_ca.key.pem"
}

rule() { # rule TOPIC-EXPRESSION ACCESS-CONTROLLED
    cat <<RULE
        <topic_rule>
          <topic_expression>$1</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>$2</enable_read_access_control>
          <enable_write_access_control>$2</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
RULE
}
governance() { # governance ACCESS-CONTROLLED
    cat <<GOV
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
GOV
    # (RustDDS refuses an endpoint whose topic matches no rule: the catch-all comes last)
    rule rt/gimbal/commands "$1"
    rule 'r[qr]/slew/solve*' "$1"
    rule '*' "$1"
    cat <<GOV
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
GOV
}
governance true > "$CA/governance.xml"
governance false > "$CA/governance_lax.xml"
sign "$CA/governance.xml" "$CA/governance.p7s"
sign "$CA/governance_lax.xml" "$CA/governance_lax.p7s"

{
    cat <<PERM
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
PERM
    grant() { # grant NAME TOPICS
        cat <<PERM
    <grant name="$1">
      <subject_name>CN=$1,O=slew test</subject_name>
      <validity><not_before>2024-01-01T00:00:00</not_before><not_after>2035-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
        <publish><topics>$2</topics></publish>
        <subscribe><topics>$2</topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
PERM
    }
    for n in "${names[@]}"; do
        grant "$n" "<topic>*</topic>"
    done
    if [[ -n "$stranger" ]]; then
        grant "$stranger" "<topic>ros_discovery_info</topic><topic>rt/rosout</topic><topic>rt/parameter_events</topic><topic>rt/clock</topic><topic>rt/stranger/*</topic>"
    fi
    echo "  </permissions>"
    echo "</dds>"
} > "$CA/permissions.xml"
sign "$CA/permissions.xml" "$CA/permissions.p7s"

for n in "${names[@]}" $stranger; do
    d="$OUT/$n"
    mkdir -p "$d"
    q openssl req -newkey param:"$CA/ec.pem" -nodes -sha256 -keyout "$d/key.pem" \
        -out "$d/req.pem" -subj "/O=slew test/CN=$n"
    q openssl x509 -req -sha256 -days $DAYS -in "$d/req.pem" -CA "$CA/identity_ca.cert.pem" \
        -CAkey "$CA/identity_ca.key.pem" -set_serial "0x$(openssl rand -hex 8)" -out "$d/cert.pem"
    rm "$d/req.pem"
    cp "$CA/identity_ca.cert.pem" "$CA/permissions_ca.cert.pem" "$CA/governance.p7s" \
        "$CA/permissions.p7s" "$d/"
    q openssl verify -CAfile "$CA/identity_ca.cert.pem" "$d/cert.pem"
done
if [[ -n "$stranger" ]]; then
    cp "$CA/governance_lax.p7s" "$OUT/$stranger/governance.p7s"
fi
for doc in permissions governance governance_lax; do
    q openssl smime -verify -in "$CA/$doc.p7s" -CAfile "$CA/permissions_ca.cert.pem" -out /dev/null
done
echo "enclaves in $OUT: ${names[*]}${stranger:+ (stranger: $stranger)}"
