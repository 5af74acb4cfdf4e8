"""The A2ML block that declares the ``IF_DATA XCP`` section mbd's A2L files use.

An A2L's ``IF_DATA`` is read through the A2ML grammar in the same file, so a parser can
check it.  This one declares the part of the ASAM MCD-1 XCP description an mbd target
uses: the protocol layer (version, timeouts T1..T7, MAX_CTO, MAX_DTO, byte order, address
granularity, optional commands), dynamic DAQ with timestamps and events, and the XCP on
CAN transport layer (CAN identifiers of master and slave, baud rate, and the ``CAN_FD``
block of XCP on CAN FD: maximum DLC, data-phase baud rate, bit timing), with the keywords
and field order of the XCP standard (part 2, protocol layer; XCP on CAN) for this subset.
"""

__all__ = ["XCP_A2ML"]

XCP_A2ML = """\
    /begin A2ML
      struct Protocol_Layer {
        uint;
        uint;
        uint;
        uint;
        uint;
        uint;
        uint;
        uint;
        uchar;
        uint;
        enum {
          "BYTE_ORDER_MSB_LAST" = 0,
          "BYTE_ORDER_MSB_FIRST" = 1
        };
        enum {
          "ADDRESS_GRANULARITY_BYTE" = 1,
          "ADDRESS_GRANULARITY_WORD" = 2,
          "ADDRESS_GRANULARITY_DWORD" = 4
        };
        taggedstruct {
          ("OPTIONAL_CMD" enum {
            "GET_COMM_MODE_INFO" = 0xFB,
            "SET_MTA" = 0xF6,
            "UPLOAD" = 0xF5,
            "SHORT_UPLOAD" = 0xF4,
            "DOWNLOAD" = 0xF0,
            "SHORT_DOWNLOAD" = 0xED,
            "SET_DAQ_PTR" = 0xE2,
            "WRITE_DAQ" = 0xE1,
            "SET_DAQ_LIST_MODE" = 0xE0,
            "START_STOP_DAQ_LIST" = 0xDE,
            "START_STOP_SYNCH" = 0xDD,
            "GET_DAQ_PROCESSOR_INFO" = 0xDA,
            "FREE_DAQ" = 0xD6,
            "ALLOC_DAQ" = 0xD5,
            "ALLOC_ODT" = 0xD4,
            "ALLOC_ODT_ENTRY" = 0xD3
          })*;
        };
      };
      struct Event {
        char[101];
        char[9];
        uint;
        enum {
          "DAQ" = 1,
          "STIM" = 2,
          "DAQ_STIM" = 3
        };
        uchar;
        uchar;
        uchar;
        uchar;
      };
      struct Daq {
        enum {
          "STATIC" = 0,
          "DYNAMIC" = 1
        };
        uint;
        uint;
        uchar;
        enum {
          "OPTIMISATION_TYPE_DEFAULT" = 0
        };
        enum {
          "ADDRESS_EXTENSION_FREE" = 0,
          "ADDRESS_EXTENSION_ODT" = 1,
          "ADDRESS_EXTENSION_DAQ" = 3
        };
        enum {
          "IDENTIFICATION_FIELD_TYPE_ABSOLUTE" = 0,
          "IDENTIFICATION_FIELD_TYPE_RELATIVE_BYTE" = 1
        };
        enum {
          "GRANULARITY_ODT_ENTRY_SIZE_DAQ_BYTE" = 1
        };
        uchar;
        enum {
          "NO_OVERLOAD_INDICATION" = 0
        };
        taggedstruct {
          "TIMESTAMP_SUPPORTED" struct {
            uint;
            enum {
              "NO_TIME_STAMP" = 0,
              "SIZE_BYTE" = 1,
              "SIZE_WORD" = 2,
              "SIZE_DWORD" = 4
            };
            enum {
              "UNIT_1NS" = 0,
              "UNIT_10NS" = 1,
              "UNIT_100NS" = 2,
              "UNIT_1US" = 3,
              "UNIT_10US" = 4,
              "UNIT_100US" = 5,
              "UNIT_1MS" = 6
            };
          };
          (block "EVENT" struct Event)*;
        };
      };
      struct Can_Parameters {
        uint;
        taggedstruct {
          "CAN_ID_BROADCAST" ulong;
          "CAN_ID_MASTER" ulong;
          "CAN_ID_SLAVE" ulong;
          "BAUDRATE" ulong;
          "MAX_DLC_REQUIRED" ;
          block "CAN_FD" struct {
            taggedstruct {
              "MAX_DLC" uint;
              "CAN_FD_DATA_TRANSFER_BAUDRATE" ulong;
              "SAMPLE_POINT" uchar;
              "BTL_CYCLES" uchar;
              "SJW" uchar;
              "SYNC_EDGE" enum {
                "SINGLE" = 1,
                "DUAL" = 2
              };
              "MAX_DLC_REQUIRED" ;
              "SECONDARY_SAMPLE_POINT" uchar;
              "TRANSCEIVER_DELAY_COMPENSATION" enum {
                "OFF" = 0,
                "ON" = 1
              };
            };
          };
        };
      };
      block "IF_DATA" taggedunion if_data {
        "XCP" struct {
          taggedstruct {
            block "PROTOCOL_LAYER" struct Protocol_Layer;
            block "DAQ" struct Daq;
            block "XCP_ON_CAN" struct Can_Parameters;
          };
        };
      };
    /end A2ML"""
