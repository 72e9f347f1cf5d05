"""The secured fabric (issue 26): who may put, subscribe, answer and call what
(:mod:`~hsgnav.security.acl`), and the folder of certificates and passwords that
``hsgnav secure init`` writes (:mod:`~hsgnav.security.credentials`). docs/SECURITY.md
shows them in use."""
