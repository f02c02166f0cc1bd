<?xml version="1.0"?>
<!DOCTYPE scene [
  <!ENTITY a "aaaaaaaaaa">
  <!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">
]>
<scene>&b;</scene>
