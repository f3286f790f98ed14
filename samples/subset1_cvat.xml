<?xml version='1.0' encoding='utf-8'?>
<annotations>
  <version>1.1</version>
  <meta>
    <task>
      <size>1</size>
      <mode>annotation</mode>
      <z_order>True</z_order>
      <labels>
        <label>
          <name>Scissors</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>Starkist Tuna Fish can</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>Cheez-it Cracker box</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>Tomato Soup can</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>Small Clamp</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>French's Mustard bottle</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>Plastic banana</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>Mug</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>Meat can</name>
          <type>any</type>
          <attributes />
        </label>
        <label>
          <name>Foam Brick</name>
          <type>any</type>
          <attributes />
        </label>
      </labels>
    </task>
  </meta>
  <image id="0" name="subset1_scene.jpg" width="1280" height="720">
    <polygon label="Scissors" source="manual" occluded="0" z_order="1" points="585.22,194.18;578.79,201.03;576.86,208.33;580.82,218.25;587.85,224.19;598.52,228.62;626.36,231.37;656.57,223.86;657.60,245.63;641.67,241.54;612.07,243.25;588.67,254.16;582.28,261.88;580.41,270.13;584.35,279.75;591.43,286.54;615.44,294.54;644.45,292.88;667.38,282.18;673.64,274.62;676.20,264.62;670.55,253.92;872.43,230.14;875.57,228.39;875.24,223.79;863.29,224.10;876.75,221.32;876.55,216.68;667.23,216.17;672.65,202.82;669.89,195.79;662.72,189.72;638.29,182.68;608.68,184.38" />
    <polygon label="Starkist Tuna Fish can" source="manual" occluded="0" z_order="2" points="638.02,325.89;619.21,335.97;604.43,351.37;595.13,370.58;592.23,391.72;596.00,412.73;606.08,431.54;621.48,446.31;640.69,455.61;661.83,458.51;682.84,454.74;701.65,444.66;716.42,429.26;725.72,410.05;728.62,388.91;724.85,367.91;714.77,349.10;699.37,334.32;680.16,325.02;659.02,322.12" />
    <polygon label="Cheez-it Cracker box" source="manual" occluded="0" z_order="3" points="330.44,254.36;489.22,570.63;727.18,451.17;568.40,134.90" />
    <polygon label="Tomato Soup can" source="manual" occluded="0" z_order="4" points="780.49,135.65;755.36,140.75;724.12,153.50;693.01,171.36;684.90,179.53;746.16,329.61;844.23,289.58;782.97,139.50" />
    <polygon label="Small Clamp" source="manual" occluded="0" z_order="5" points="804.42,152.31;850.78,202.63;784.64,192.79;780.38,197.71;776.53,220.80;868.03,237.71;914.21,257.89;925.70,253.62;940.29,226.05;893.02,196.30;826.85,129.37;809.40,146.02" />
    <polygon label="Plastic banana" source="manual" occluded="0" z_order="6" points="521.62,250.50;521.55,318.54;536.31,318.88;524.94,323.55;522.92,325.45;538.75,375.20;557.60,369.71;541.63,381.63;579.28,435.13;589.49,433.85;583.55,440.56;641.32,487.26;662.58,464.04;624.00,408.77;598.08,354.65;583.20,307.92;573.75,250.54;576.02,182.01;539.47,170.51;521.68,246.23;525.98,247.45" />
    <polygon label="French's Mustard bottle" source="manual" occluded="0" z_order="7" points="777.58,427.91;786.93,431.34;778.47,505.65;778.95,508.66;786.25,513.83;805.24,522.59;820.90,527.17;830.18,526.68;864.28,454.44;872.94,456.59;944.69,211.40;924.93,198.75;894.66,189.90;859.76,186.55;847.37,189.41" />
    <polygon label="Foam Brick" source="manual" occluded="0" z_order="8" points="399.59,263.45;396.68,265.95;326.61,368.78;325.34,372.41;326.06,376.19;328.56,379.10;393.02,423.02;396.65,424.29;422.61,417.69;425.26,415.42;488.84,322.11;489.99,318.82;489.34,315.39;487.06,312.75;428.57,272.89;403.37,262.73" />
    <polygon label="Meat can" source="manual" occluded="0" z_order="9" points="736.89,438.18;646.31,482.20;639.95,487.71;637.20,495.66;636.62,524.07;638.54,534.05;664.31,587.06;670.97,594.75;680.58,598.07;690.57,596.14;800.12,542.90;807.80,536.24;811.12,526.63;809.20,516.64;783.43,463.63;776.77,455.95;753.09,439.34;745.14,436.59" />
    <polygon label="Mug" source="manual" occluded="0" z_order="10" points="619.67,182.46;604.20,201.92;595.49,225.21;594.41,250.05;601.07,274.01;606.98,287.07;618.62,304.65;635.13,317.78;654.89,325.16;675.96,326.07;696.28,320.44;723.65,302.00;778.01,332.74;796.29,329.12;809.69,305.43;746.48,269.68;751.26,256.87;752.34,232.02;745.69,208.06;731.96,187.33;712.50,171.86;689.21,163.15;664.36,162.08;640.40,168.73" />
  </image>
</annotations>
