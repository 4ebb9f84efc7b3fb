"""Security profiles: test certificates and per-peer credentials for Zenoh's TLS,
mutual TLS, user/password authentication and access control (docs/security.md).

- :mod:`.certs`    -- a test CA, one certificate per peer and client, a password dictionary
- :mod:`.commands` -- ``opportune certs OUTDIR``
"""
