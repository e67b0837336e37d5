"""Names MatIEC cannot give to a POU or a type: every variable name declared in OpenPLC's
standard library (webserver/lib/*.txt, read by iec2c before the program). A POU or type of
such a name turns that variable's declaration in the library into a syntax error, so iec2c
fails inside the library's own files, for some names with a segmentation fault. Read off
OpenPLC v3 bb35f69; tests/sim_plc/test_matiec_build.py reads them again from the library
and has iec2c refuse each.
"""
LIBRARY_VARIABLE_NAMES = frozenset((
    "AC_OPTO1", "AC_OPTO2", "AC_OPTO3", "AC_OPTO4", "ADC1", "ADC2", "ADC3", "ADC4", "ADC5", "ADC6", "ADC7",
    "ADC8", "AUTO", "BUSY", "BUTTON", "BYTES_RECEIVED", "BYTES_SENT", "CD", "CDT", "CD_T", "CH1_RANGE",
    "CH2_RANGE", "CH3_RANGE", "CH4_RANGE", "CLAIM", "CLK", "CLOSE", "CONNECT", "CU", "CURRENT_TIME", "CU_T",
    "CV", "CYCLE", "DRY_C1", "DRY_C2", "DRY_C3", "DRY_C4", "DRY_C5", "DRY_C6", "DRY_C7", "DRY_C8", "DTERM",
    "DUMMY", "EPS", "ERROR", "ET", "FREQ1", "FREQ2", "FREQ3", "FREQ4", "G", "I0_10V1", "I0_10V2", "I0_10V3",
    "I0_10V4", "I1", "I10", "I11", "I12", "I13", "I14", "I15", "I16", "I2", "I3", "I4", "I4_20MA1", "I4_20MA2",
    "I4_20MA3", "I4_20MA4", "I5", "I6", "I7", "I8", "I9", "IN", "IN0", "IN1", "IN1_T", "IN2", "IN2_T", "IN3_T",
    "IN4_T", "IN5_T", "IN6_T", "IN7_T", "IN8_T", "INIT", "IP_ADDRESS", "ITERM", "K", "KP", "L", "LD", "LED1",
    "LED2", "LED3", "LED4", "M", "MN", "MOS1", "MOS2", "MOS3", "MOS4", "MOS5", "MOS6", "MOS7", "MOS8", "MSG",
    "MX", "N", "O1", "O10", "O11", "O12", "O13", "O14", "O15", "O16", "O2", "O3", "O4", "O5", "O6", "O7", "O8",
    "O9", "OFFSET", "OPTO1", "OPTO2", "OPTO3", "OPTO4", "OPTO5", "OPTO6", "OPTO7", "OPTO8", "OUT", "OWB_T1",
    "OWB_T2", "OWB_T3", "OWB_T4", "P", "PDT", "PORT", "PREV_IN", "PT", "PV", "PWM1", "PWM2", "PWM3", "PWM4",
    "Q", "Q0_10V1", "Q0_10V2", "Q0_10V3", "Q0_10V4", "Q1", "Q4_20MA1", "Q4_20MA2", "Q4_20MA3", "Q4_20MA4",
    "QD", "QOD1", "QOD2", "QOD3", "QOD4", "QU", "Q_INTERNAL", "R", "R1", "READ", "RECEIVE", "RELAY1", "RELAY2",
    "RELAY3", "RELAY4", "RELAY5", "RELAY6", "RELAY7", "RELAY8", "RELEASE", "RUN", "S", "S1", "SEND", "SLOT",
    "SOCKET_ID", "SP", "STACK", "START_TIME", "STATE", "SUCCESS", "T", "TD", "TEMP1", "TEMP2", "TEMP3",
    "TEMP4", "TEMP5", "TEMP6", "TEMP7", "TEMP8", "TR", "TRIAC1", "TRIAC2", "TRIAC3", "TRIAC4", "UDP", "UNITS",
    "UNIV1", "UNIV2", "UNIV3", "UNIV4", "UNIV5", "UNIV6", "UNIV7", "UNIV8", "X0", "X1", "X2", "X3", "XI",
    "XIN", "XIN1", "XIN2", "XOUT",
))

# Words iec2c reserves (keywords, type names, the implicit EN / ENO of every POU) that the
# tree-sitter grammar takes as names: a variable, POU or type named so is refused by MatIEC.
# tests/sim_plc/test_matiec_build.py has iec2c refuse each as a variable name.
RESERVED_WORDS = frozenset((
    "ACTION", "ANY", "ANY_BIT", "ANY_DATE", "ANY_DERIVED", "ANY_ELEMENTARY", "ANY_INT", "ANY_MAGNITUDE",
    "ANY_NUM", "ANY_REAL", "ANY_STRING", "AT", "BOOL", "BY", "BYTE", "CONFIGURATION", "CONSTANT", "DATE",
    "DATE_AND_TIME", "DINT", "DT", "DWORD", "EN", "ENO", "FROM", "INITIAL_STEP", "INT", "LINT", "LREAL",
    "LWORD", "NON_RETAIN", "NULL", "ON", "READ_ONLY", "READ_WRITE", "REAL", "REF", "REF_TO", "RESOURCE",
    "RETAIN", "SINT", "STEP", "STRING", "TASK", "TIME", "TIME_OF_DAY", "TOD", "TRANSITION", "UDINT", "UINT",
    "ULINT", "USINT", "VAR", "WITH", "WORD", "WSTRING",
))
