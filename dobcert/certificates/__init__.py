"""certificates layer: the Certifier, the certificate objects, their files and their verification
(cells, box partitions, recovery certificates, reuse of a neighbour's P), above :mod:`dobcert.lmi`."""
