"""The human branch's rules: one module per rule, named after it, whose function of the same
name reads the rule's files, calls the algorithms of ``capture4d.human``, and writes its outputs."""
