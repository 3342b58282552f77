# proto/: swimcap.proto, TCP framing, signed UDP datagrams (issue 2).
