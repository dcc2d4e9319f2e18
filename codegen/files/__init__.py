"""files - how ccgen reads and writes files: checked destinations, atomic writes, strict CSV tables, folder locks."""
