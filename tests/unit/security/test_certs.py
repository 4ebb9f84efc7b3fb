"""``opportune certs`` (components/security/certs.py): a CA, a certificate per name, private files."""

from __future__ import annotations

import stat

from cryptography import x509

from opportune.components.cli import main
from opportune.components.security.certs import DEFAULT_NAMES


def test_certs_makes_a_ca_a_certificate_per_name_and_private_files(tmp_path, capsys):
    assert main(["certs", str(tmp_path / "c")]) == 0
    folder = tmp_path / "c"
    for name in DEFAULT_NAMES:
        cert = x509.load_pem_x509_certificate((folder / f"{name}.pem").read_bytes())
        assert cert.subject.get_attributes_for_oid(x509.NameOID.COMMON_NAME)[0].value == name
        assert stat.S_IMODE((folder / f"{name}.key").stat().st_mode) == 0o600
    assert stat.S_IMODE((folder / "users.txt").stat().st_mode) == 0o600
    assert main(["certs", str(folder)]) == 2  # a second CA would orphan the first one's certificates
    assert "credentials_exist" in capsys.readouterr().err
