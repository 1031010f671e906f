"""``npam bag …``: bag maintenance.

``npam bag recover BAG`` makes a bag whose recording was cut short (the
recorder killed with SIGKILL, a power cut) readable again by every reader
(rosbag2, ``rosbags``, ``npam-replay``, ``npam compare``): each file without
its summary is rewritten from its intact records and ``metadata.yaml`` is
written from what the files hold (:func:`npam_ros.io.bag.recover_bag`).
"""

from __future__ import annotations

import json

from npam_ros.cli.common import table
from npam_ros.io.bag import BagReader, recover_bag


def cmd_recover(args) -> int:
    """``npam bag recover BAG``: rewrite damaged files, then check the bag reads whole."""
    result = recover_bag(args.bag, backup=not args.no_backup)
    reader = BagReader(args.bag)   # ValueError (exit 2) if it still does not read
    read = sum(1 for _ in reader.messages(decode=False))
    if args.json:
        print(json.dumps({
            'bag': str(result.path), 'messages': result.message_count, 'read_back': read,
            'metadata_written': result.metadata_written,
            'files': [{'path': str(f.path), 'state': f.state, 'messages': f.messages,
                       'lost_bytes': f.lost_bytes,
                       'backup': str(f.backup) if f.backup else None, 'problem': f.problem}
                      for f in result.files]}, indent=2))
        return 0
    rows = []
    for f in result.files:
        if f.state == 'recovered':
            text = (f'recovered {f.messages} messages ({f.problem}; {f.lost_bytes} bytes after '
                    'the last intact record dropped)'
                    + (f'; original kept as {f.backup.name}' if f.backup else ''))
        elif f.state == 'missing':
            text = f'missing ({f.problem}): left out'
        else:
            text = f'intact, {f.messages} messages'
        rows.append((f.path.name, text))
    rows.append(('metadata.yaml', 'written from the files' if result.metadata_written
                 else ('unchanged' if result.path.is_dir() else 'none (a single .mcap file)')))
    rows.append(('bag', f'{result.path}: {read} messages read back'
                 + ('' if result.changed else ' (nothing to recover)')))
    print(table(rows))
    return 0


def add_parser(sub) -> None:
    """Add ``bag`` and its sub-commands to the ``npam`` sub-parsers ``sub``."""
    bag = sub.add_parser('bag', help='bag maintenance: recover a recording cut short',
                         description=__doc__.split('\n')[0])
    cmds = bag.add_subparsers(dest='bag_command', required=True)
    p = cmds.add_parser('recover', help='make a bag whose recording was killed readable: '
                        'rewrite the files that lack their summary, write metadata.yaml')
    p.add_argument('bag', help='bag directory (rosbag2 layout) or .mcap file')
    p.add_argument('--no-backup', action='store_true',
                   help='do not keep the damaged originals as NAME.mcap.crashed')
    p.add_argument('--json', action='store_true', help='print JSON instead of a table')
    p.set_defaults(func=cmd_recover)
