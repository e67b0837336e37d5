"""The gateway's side of the PLC: the exchange map (read from the file that
`sprayer plc build` derives from the ST), one link interface with Modbus TCP
and S7 behind it, and the flow-log reader."""
