"""Reading and writing files: ``codecs`` (atomic write, hash, JSON, images), ``staging`` (staged
writes that land all at once), ``tables`` (CSV tables), ``manifest`` and ``journal`` (resume)."""
